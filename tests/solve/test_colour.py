"""Light colours and their shares from per-channel shares."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.color import LUMINANCE_WEIGHTS, cct_to_rgb
from lightest.solve import light_colours
from lightest.solve.colour import colour_shares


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
