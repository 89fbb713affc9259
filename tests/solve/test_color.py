"""Light colors and their shares from per-channel shares."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.color import LUMINANCE_WEIGHTS, cct_to_rgb
from lightest.solve.color import color_shares, light_colors


def test_light_colors_from_shares() -> None:
    warm, cool = cct_to_rgb(2700), cct_to_rgb(6500)
    intensities = np.array([0.3, 0.7])  # ambient (cool), one warm light
    sources = np.stack([cool, warm]) * intensities[:, None]
    lit = sources.sum(axis=0)
    shares = (sources / lit).T  # (3 channels, ambient + 1 light)
    colors = light_colors(shares, lit * 7.0)  # lit color only up to scale
    np.testing.assert_allclose(colors, np.stack([cool, warm]), atol=1e-12)
    assert np.isnan(light_colors(np.array([[1.0, 0.0]] * 3))[1]).all()


def test_color_shares_make_share_times_color_the_irradiance() -> None:
    colors = np.stack([cct_to_rgb(9000), cct_to_rgb(2700), np.ones(3)])
    intensities = np.array([0.25, 0.45, 0.3])  # of intensity x color, as the synth truth
    luminance = intensities * (colors @ LUMINANCE_WEIGHTS)
    grey = luminance / luminance.sum()  # what the grey fit measures
    assert grey[1] < 0.35  # a 2700 K light's luminance is about half its red channel's
    np.testing.assert_allclose(color_shares(grey, colors), intensities, atol=1e-12)
    # White sources keep their shares; one of unknown color keeps its share's scale.
    np.testing.assert_allclose(color_shares(grey, np.ones((3, 3))), grey)
    unknown = colors.copy()
    unknown[2] = np.nan
    shares = color_shares(grey, unknown)
    assert shares[0] / shares[1] == pytest.approx(intensities[0] / intensities[1])
    assert shares.sum() == pytest.approx(1.0)
