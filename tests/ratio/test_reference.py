"""Reference images: frame means, image files, and the range stated by truth.json."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from lightest.interfaces import RGBDFrame
from lightest.ratio import find_reference_frames, load_reference_image, mean_color
from lightest.recordings import RecordingError


def frame(index: int, value: int) -> RGBDFrame:
    color = np.full((2, 3, 3), value, np.uint8)
    return RGBDFrame(index, index / 30, color, np.ones((2, 3), np.float32))


def test_mean_color() -> None:
    mean, count = mean_color(frame(i, v) for i, v in enumerate((10, 20, 255)))
    assert count == 3 and mean.dtype == np.float32
    np.testing.assert_allclose(mean, 95.0)
    with pytest.raises(ValueError, match="no frames"):
        mean_color([])


def test_reference_range_from_truth_json(tmp_path) -> None:
    recording = tmp_path / "recording.db3"
    recording.write_bytes(b"")
    assert find_reference_frames(recording) is None
    (tmp_path / "truth.json").write_text(json.dumps({"reference_frames": [0, 8]}))
    assert find_reference_frames(recording) == (0, 8)
    folder = tmp_path / "recording_tum"
    folder.mkdir()
    (folder / "truth.json").write_text(json.dumps({"reference_frames": [2, 5]}))
    assert find_reference_frames(folder) == (2, 5)  # inside the folder wins


@pytest.mark.parametrize("text", ["{", json.dumps({"reference_frames": [5, 2]})])
def test_malformed_truth_raises_naming_the_file(tmp_path, text: str) -> None:
    (tmp_path / "truth.json").write_text(text)
    with pytest.raises(RecordingError, match=r"truth\.json"):
        find_reference_frames(tmp_path / "recording.bag")


def test_reference_image_files(tmp_path) -> None:
    rgb = np.random.default_rng(0).integers(0, 256, (4, 5, 3)).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "ref.png"), rgb[..., ::-1])
    np.testing.assert_array_equal(load_reference_image(tmp_path / "ref.png"), rgb)
    cv2.imwrite(str(tmp_path / "ref16.png"), (rgb[..., ::-1].astype(np.uint16) * 257))
    np.testing.assert_allclose(load_reference_image(tmp_path / "ref16.png"), rgb, atol=1e-3)
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(RecordingError, match=r"bad\.png"):
        load_reference_image(tmp_path / "bad.png")
