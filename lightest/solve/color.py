"""Light colors from per-channel intensities (their CCT: :func:`lightest.color.rgb_to_cct`).

Per-channel ratio maps give each light's share of the lit irradiance *in that channel*; the
irradiance color of fully lit pixels (``lit_rgb``, up to scale) turns shares into colors,
and the colors turn the grey fit's shares of the luminance into shares of ``intensity ×
color`` (:func:`color_shares`).
Without it the lit irradiance is taken to be white (a white-balanced camera, or a grey plane
in a scene whose lights average to white).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lightest.color import LUMINANCE_WEIGHTS

if TYPE_CHECKING:
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]


def light_colors(shares: npt.ArrayLike, lit_rgb: npt.ArrayLike | None = None) -> Array:
    """Colors (k+1, 3), largest channel 1, of ambient and lights from (3, k+1) per-channel
    shares; a source with no irradiance in any channel gets NaN."""
    shares = np.asarray(shares, dtype=np.float64)
    lit = np.ones(3) if lit_rgb is None else np.asarray(lit_rgb, dtype=np.float64).reshape(3)
    absolute = (shares * lit[:, None]).T
    peak = absolute.max(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(peak > 1e-9, absolute / np.where(peak > 1e-9, peak, 1.0), np.nan)


def color_shares(shares: npt.ArrayLike, colors: npt.ArrayLike) -> Array:
    """Shares (k+1,) of ambient and lights in which ``share × color`` is each one's
    irradiance, from their (k+1,) shares of the luminance and (k+1, 3) colors (largest
    channel 1).

    The grey fit shares out luminance, but a tinted source's luminance is below its largest
    channel's (a 2700 K light's is about half), so its luminance share understates the
    ``intensity × color`` that renderers and the synthetic truth use. A source of unknown
    color (NaN) keeps the scale of its luminance share.
    """
    shares = np.asarray(shares, dtype=np.float64)
    luminance = np.asarray(colors, dtype=np.float64) @ LUMINANCE_WEIGHTS
    scaled = shares / np.where(np.isfinite(luminance) & (luminance > 0), luminance, 1.0)
    total = float(scaled.sum())
    return scaled / total if total > 0 else shares
