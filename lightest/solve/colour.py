"""Light colours from per-channel intensities, and their correlated colour temperature.

Per-channel ratio maps give each light's share of the lit irradiance *in that channel*; the
irradiance colour of fully lit pixels (``lit_rgb``, up to scale) turns shares into colours,
and the colours turn the grey fit's shares of the luminance into shares of ``intensity ×
color`` (:func:`colour_shares`).
Without it the lit irradiance is taken to be white (a white-balanced camera, or a grey plane
in a scene whose lights average to white).

The CCT is the temperature of the nearest point of the Planckian locus in the CIE 1960 (u, v)
plane (Robertson's criterion: isotemperature lines are the locus normals there), using the
locus of :mod:`lightest.synth.colorimetry`, so that :func:`rgb_to_cct` inverts its
``cct_to_rgb``.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

import numpy as np

from lightest.ratio.color import LUMINANCE_WEIGHTS, RGB_TO_XYZ
from lightest.synth.colorimetry import CCT_RANGE_K, planckian_xy

if TYPE_CHECKING:
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Locus sampling step in mired (1e6 / K): 1 mired is ~40 K at 6500 K.
_MIRED_STEP = 0.5


def _uv(xy: Array) -> Array:
    """CIE 1960 (u, v) of (..., 2) CIE 1931 (x, y)."""
    x, y = xy[..., 0], xy[..., 1]
    denominator = -2.0 * x + 12.0 * y + 3.0
    return np.stack([4.0 * x / denominator, 6.0 * y / denominator], axis=-1)


@cache
def _locus() -> tuple[Array, Array]:
    """Mired values (P,) and their locus points (P, 2) in (u, v), hot to cold."""
    mired = np.arange(1e6 / CCT_RANGE_K[1], 1e6 / CCT_RANGE_K[0], _MIRED_STEP)
    uv = _uv(np.array([planckian_xy(1e6 / m) for m in mired]))
    mired.setflags(write=False)
    uv.setflags(write=False)
    return mired, uv


def rgb_to_xy(rgb: npt.ArrayLike) -> Array:
    """CIE 1931 chromaticity (..., 2) of (..., 3) linear sRGB (NaN for black)."""
    xyz = np.asarray(rgb, dtype=np.float64) @ RGB_TO_XYZ.T
    total = xyz.sum(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, xyz[..., :2] / np.where(total > 0, total, 1.0), np.nan)


def xy_to_cct(xy: npt.ArrayLike) -> Array:
    """CCT in kelvin (...,) of (..., 2) chromaticities, clamped to the locus' range."""
    xy = np.asarray(xy, dtype=np.float64)
    mired, locus = _locus()
    start, segment = locus[:-1], np.diff(locus, axis=0)
    query = _uv(xy.reshape(-1, 2))[:, None, :]
    # Project every query on every locus segment and keep the nearest foot point.
    t = np.clip(
        np.einsum("qsc,sc->qs", query - start, segment) / np.einsum("sc,sc->s", segment, segment),
        0.0,
        1.0,
    )
    distance = np.linalg.norm(start + t[..., None] * segment - query, axis=-1)
    nearest = np.argmin(np.where(np.isfinite(distance), distance, np.inf), axis=1)
    rows = np.arange(len(nearest))
    kelvin = 1e6 / (mired[nearest] + t[rows, nearest] * _MIRED_STEP)
    kelvin[~np.all(np.isfinite(xy.reshape(-1, 2)), axis=1)] = np.nan
    return kelvin.reshape(xy.shape[:-1])


def rgb_to_cct(rgb: npt.ArrayLike) -> Array:
    """CCT in kelvin (...,) of (..., 3) linear sRGB colours (NaN for black)."""
    return xy_to_cct(rgb_to_xy(rgb))


def light_colours(shares: npt.ArrayLike, lit_rgb: npt.ArrayLike | None = None) -> Array:
    """Colours (k+1, 3), largest channel 1, of ambient and lights from (3, k+1) per-channel
    shares; a source with no irradiance in any channel gets NaN."""
    shares = np.asarray(shares, dtype=np.float64)
    lit = np.ones(3) if lit_rgb is None else np.asarray(lit_rgb, dtype=np.float64).reshape(3)
    absolute = (shares * lit[:, None]).T
    peak = absolute.max(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(peak > 1e-9, absolute / np.where(peak > 1e-9, peak, 1.0), np.nan)


def colour_shares(shares: npt.ArrayLike, colours: npt.ArrayLike) -> Array:
    """Shares (k+1,) of ambient and lights in which ``share × colour`` is each one's
    irradiance, from their (k+1,) shares of the luminance and (k+1, 3) colours (largest
    channel 1).

    The grey fit shares out luminance, but a tinted source's luminance is below its largest
    channel's (a 2700 K light's is about half), so its luminance share understates the
    ``intensity × color`` that renderers and the synthetic truth use. A source of unknown
    colour (NaN) keeps the scale of its luminance share.
    """
    shares = np.asarray(shares, dtype=np.float64)
    luminance = np.asarray(colours, dtype=np.float64) @ LUMINANCE_WEIGHTS
    scaled = shares / np.where(np.isfinite(luminance) & (luminance > 0), luminance, 1.0)
    total = float(scaled.sum())
    return scaled / total if total > 0 else shares
