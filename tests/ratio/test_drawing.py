"""Fig. 2-style pictures and atomic writes."""

from __future__ import annotations

import pickle

import cv2
import numpy as np
import pytest

from lightest.ratio import ratio_image, save_npy, save_png
from lightest.ratio.estimator import RatioMap


def small_map() -> RatioMap:
    delta = np.array([[np.nan, 1.0, 0.5], [np.nan, np.nan, 0.0]], np.float32)
    plane = np.array([[False, True, True], [False, True, True]])
    occluders = np.array([[True, False, False], [False, False, False]])
    return RatioMap(
        delta=delta,
        plane=plane,
        occluders=occluders,
        background=~plane & ~occluders,
        unmatched=plane & np.isnan(delta),
        filled=np.zeros_like(plane),
    )


def test_picture_colors() -> None:
    image = ratio_image(small_map())
    assert image.dtype == np.uint8 and image.shape == (2, 3, 3)
    np.testing.assert_array_equal(image[0, 0], (0, 0, 255))  # occluder: blue
    np.testing.assert_array_equal(image[1, 0], (255, 0, 0))  # background: red
    np.testing.assert_array_equal(image[0, 1], (255, 255, 255))  # lit: white
    np.testing.assert_array_equal(image[0, 2], (128, 128, 128))  # ratio 0.5: grey
    np.testing.assert_array_equal(image[1, 2], (0, 0, 0))  # ratio 0: black
    np.testing.assert_array_equal(image[1, 1], (0, 255, 0))  # unmatched: green


def test_saves_round_trip_and_leave_no_temporaries(tmp_path) -> None:
    image = ratio_image(small_map())
    save_png(tmp_path / "a.png", image)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "a.png"))[..., ::-1], image)
    grey = image[..., 1]
    save_png(tmp_path / "grey.png", grey)
    np.testing.assert_array_equal(
        cv2.imread(str(tmp_path / "grey.png"), cv2.IMREAD_UNCHANGED), grey
    )
    save_npy(tmp_path / "a.npy", small_map().delta)
    save_npy(tmp_path / "a.npy", small_map().delta)  # replacing an existing file
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), small_map().delta)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npy", "a.png", "grey.png"]


def test_failed_save_leaves_nothing(tmp_path) -> None:
    unpicklable = np.array([lambda: None], dtype=object)
    with pytest.raises((pickle.PicklingError, AttributeError)):
        save_npy(tmp_path / "bad.npy", unpicklable)
    assert list(tmp_path.iterdir()) == []
