"""Color conversions against scikit-image, known values and their own inverses."""

from __future__ import annotations

import numpy as np
import pytest
from skimage.color import rgb2lab

from lightest.color import (
    cct_to_rgb,
    lightness,
    linear_to_srgb,
    luminance,
    luminance_image,
    luminance_of_lightness,
    planckian_xy,
    rgb_to_cct,
    srgb8_to_linear,
    srgb_to_lab,
    srgb_to_linear,
    xy_to_cct,
)


def test_lab_matches_scikit_image() -> None:
    rgb = np.random.default_rng(0).integers(0, 256, size=(500, 3)).astype(np.uint8)
    expected = rgb2lab(rgb[None] / 255.0)[0]  # generated with skimage.color.rgb2lab (D65)
    np.testing.assert_allclose(srgb_to_lab(rgb), expected, atol=0.01)


def test_known_values() -> None:
    assert srgb8_to_linear(np.array([255.0]))[0] == pytest.approx(1.0)
    assert srgb8_to_linear(np.array([10.0]))[0] == pytest.approx(10 / 255 / 12.92)
    assert lightness(np.array([1.0]))[0] == pytest.approx(100.0)
    assert lightness(np.array([0.18]))[0] == pytest.approx(49.496, abs=1e-3)  # 18% grey
    assert luminance(np.array([[255.0, 255.0, 255.0]]))[0] == pytest.approx(1.0, abs=1e-6)


def test_inverses_and_fast_paths_agree() -> None:
    y = np.linspace(0.0, 1.0, 1001, dtype=np.float32)
    np.testing.assert_allclose(luminance_of_lightness(lightness(y)), y, atol=1e-6)
    image = np.random.default_rng(1).integers(0, 256, size=(12, 16, 3)).astype(np.uint8)
    np.testing.assert_allclose(luminance_image(image), luminance(image), atol=1e-6)


def test_srgb_round_trip_and_both_input_ranges() -> None:
    levels = np.arange(256)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(levels / 255.0)), levels / 255.0)
    np.testing.assert_allclose(srgb8_to_linear(levels), srgb_to_linear(levels / 255.0), rtol=1e-6)
    assert srgb8_to_linear(levels).dtype == np.float32


@pytest.mark.parametrize("kelvin", [2000, 2700, 3000, 3500, 4000, 4500, 5000, 6500, 8000, 10000])
def test_cct_round_trip(kelvin: float) -> None:
    assert rgb_to_cct(cct_to_rgb(kelvin)) == pytest.approx(kelvin, abs=3.0)


def test_locus_points_and_known_whites() -> None:
    kelvin = np.array([1700.0, 2500.0, 5500.0, 20000.0])
    xy = np.array([planckian_xy(k) for k in kelvin])
    np.testing.assert_allclose(xy_to_cct(xy), kelvin, rtol=2e-4)
    # D65 (sRGB white) has a CCT of about 6504 K; CIE illuminant A is 2856 K.
    assert rgb_to_cct(np.ones(3)) == pytest.approx(6504, abs=30)
    assert xy_to_cct(np.array([0.44757, 0.40745])) == pytest.approx(2856, abs=15)


def test_off_locus_colors_use_the_isotemperature_line() -> None:
    # Points displaced from the locus perpendicularly in (u, v) keep the locus' CCT.
    x, y = planckian_xy(4000.0)
    u, v = 4 * x / (-2 * x + 12 * y + 3), 6 * y / (-2 * x + 12 * y + 3)
    xa, ya = planckian_xy(3990.0)
    xb, yb = planckian_xy(4010.0)
    ua, va = 4 * xa / (-2 * xa + 12 * ya + 3), 6 * ya / (-2 * xa + 12 * ya + 3)
    ub, vb = 4 * xb / (-2 * xb + 12 * yb + 3), 6 * yb / (-2 * xb + 12 * yb + 3)
    normal = np.array([-(vb - va), ub - ua]) / np.hypot(ub - ua, vb - va)
    for offset in (-0.01, 0.01):
        uo, vo = np.array([u, v]) + offset * normal
        xo, yo = 3 * uo / (2 * uo - 8 * vo + 4), 2 * vo / (2 * uo - 8 * vo + 4)
        assert xy_to_cct(np.array([xo, yo])) == pytest.approx(4000, abs=10)


def test_black_and_vector_shapes() -> None:
    assert np.isnan(rgb_to_cct(np.zeros(3)))
    out = rgb_to_cct(np.stack([cct_to_rgb(3000), cct_to_rgb(6000), np.zeros(3)]))
    assert out.shape == (3,)
    np.testing.assert_allclose(out[:2], [3000, 6000], atol=3)


def test_color_temperatures() -> None:
    white = cct_to_rgb(6500)
    assert white.max() == 1.0
    assert white.min() > 0.92
    warm = cct_to_rgb(2700)
    assert warm[0] > warm[1] > warm[2]
    blue_share = [cct_to_rgb(t)[2] for t in (2700, 3500, 4500, 5500, 6500)]
    assert blue_share == sorted(blue_share)
