"""RGB to CCT (inverse of the synthetic scenes' CCT to RGB) and light colours."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.ratio.color import LUMINANCE_WEIGHTS
from lightest.solve import light_colours, rgb_to_cct, xy_to_cct
from lightest.solve.colour import colour_shares
from lightest.synth.colorimetry import cct_to_rgb, planckian_xy


@pytest.mark.parametrize("kelvin", [2000, 2700, 3000, 3500, 4000, 4500, 5000, 6500, 8000, 10000])
def test_round_trip_with_synth_colorimetry(kelvin: float) -> None:
    assert rgb_to_cct(cct_to_rgb(kelvin)) == pytest.approx(kelvin, abs=3.0)


def test_locus_points_and_known_whites() -> None:
    kelvin = np.array([1700.0, 2500.0, 5500.0, 20000.0])
    xy = np.array([planckian_xy(k) for k in kelvin])
    np.testing.assert_allclose(xy_to_cct(xy), kelvin, rtol=2e-4)
    # D65 (sRGB white) has a CCT of about 6504 K; CIE illuminant A is 2856 K.
    assert rgb_to_cct(np.ones(3)) == pytest.approx(6504, abs=30)
    assert xy_to_cct(np.array([0.44757, 0.40745])) == pytest.approx(2856, abs=15)


def test_off_locus_colours_use_the_isotemperature_line() -> None:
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


def test_light_colours_from_shares() -> None:
    warm, cool = cct_to_rgb(2700), cct_to_rgb(6500)
    intensities = np.array([0.3, 0.7])  # ambient (cool), one warm light
    sources = np.stack([cool, warm]) * intensities[:, None]
    lit = sources.sum(axis=0)
    shares = (sources / lit).T  # (3 channels, ambient + 1 light)
    colours = light_colours(shares, lit * 7.0)  # lit colour only up to scale
    np.testing.assert_allclose(colours, np.stack([cool, warm]), atol=1e-12)
    assert np.isnan(light_colours(np.array([[1.0, 0.0]] * 3))[1]).all()


def test_colour_shares_make_share_times_colour_the_irradiance() -> None:
    colours = np.stack([cct_to_rgb(9000), cct_to_rgb(2700), np.ones(3)])
    intensities = np.array([0.25, 0.45, 0.3])  # of intensity x colour, as the synth truth
    luminance = intensities * (colours @ LUMINANCE_WEIGHTS)
    grey = luminance / luminance.sum()  # what the grey fit measures
    assert grey[1] < 0.35  # a 2700 K light's luminance is about half its red channel's
    np.testing.assert_allclose(colour_shares(grey, colours), intensities, atol=1e-12)
    # White sources keep their shares; one of unknown colour keeps its share's scale.
    np.testing.assert_allclose(colour_shares(grey, np.ones((3, 3))), grey)
    unknown = colours.copy()
    unknown[2] = np.nan
    shares = colour_shares(grey, unknown)
    assert shares[0] / shares[1] == pytest.approx(intensities[0] / intensities[1])
    assert shares.sum() == pytest.approx(1.0)
