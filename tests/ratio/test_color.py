"""Colour conversions against scikit-image and their own inverses."""

from __future__ import annotations

import numpy as np
import pytest
from skimage.color import rgb2lab

from lightest.ratio import (
    lightness,
    luminance,
    luminance_image,
    luminance_of_lightness,
    srgb_to_lab,
    srgb_to_linear,
)


def test_lab_matches_scikit_image() -> None:
    rgb = np.random.default_rng(0).integers(0, 256, size=(500, 3)).astype(np.uint8)
    expected = rgb2lab(rgb[None] / 255.0)[0]  # generated with skimage.color.rgb2lab (D65)
    np.testing.assert_allclose(srgb_to_lab(rgb), expected, atol=0.01)


def test_known_values() -> None:
    assert srgb_to_linear(np.array([255.0]))[0] == pytest.approx(1.0)
    assert srgb_to_linear(np.array([10.0]))[0] == pytest.approx(10 / 255 / 12.92)
    assert lightness(np.array([1.0]))[0] == pytest.approx(100.0)
    assert lightness(np.array([0.18]))[0] == pytest.approx(49.496, abs=1e-3)  # 18% grey
    assert luminance(np.array([[255.0, 255.0, 255.0]]))[0] == pytest.approx(1.0, abs=1e-6)


def test_inverses_and_fast_paths_agree() -> None:
    y = np.linspace(0.0, 1.0, 1001, dtype=np.float32)
    np.testing.assert_allclose(luminance_of_lightness(lightness(y)), y, atol=1e-6)
    image = np.random.default_rng(1).integers(0, 256, size=(12, 16, 3)).astype(np.uint8)
    np.testing.assert_allclose(luminance_image(image), luminance(image), atol=1e-6)
