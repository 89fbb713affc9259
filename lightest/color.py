"""Color science: the sRGB transfer curve, luminance, CIELAB (D65) and color temperature.

Colors are linear sRGB (Rec. 709 primaries, D65 white) unless a name says otherwise.
Camera images are 8-bit sRGB; illumination ratios are physical only in linear light, so the
ratio voting starts by undoing the transfer curve (:data:`SRGB_TABLE` for uint8 input). A
light's color is scaled so that its largest channel is 1, which keeps "intensity" a plain
scalar.

The CCT of a color is the temperature of the nearest point of the Planckian locus in the CIE
1960 (u, v) plane (Robertson's criterion: isotemperature lines are the locus normals there),
using the locus of :func:`planckian_xy`, so that :func:`rgb_to_cct` inverts
:func:`cct_to_rgb`.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING, cast

import cv2
import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Linear sRGB (Rec. 709 primaries, D65) to CIE XYZ (IEC 61966-2-1), and the D65 white point.
RGB_TO_XYZ = np.array(
    [
        [0.4124564, 0.3575761, 0.1804375],
        [0.2126729, 0.7151522, 0.0721750],
        [0.0193339, 0.1191920, 0.9503041],
    ]
)
D65_WHITE = np.array([0.95047, 1.0, 1.08883])
#: Relative luminance Y of linear sRGB (the middle row of RGB_TO_XYZ).
LUMINANCE_WEIGHTS = RGB_TO_XYZ[1]
#: CIE XYZ to linear sRGB (IEC 61966-2-1).
XYZ_TO_RGB = np.array(
    [
        [3.2404542, -1.5371385, -0.4985314],
        [-0.9692660, 1.8760108, 0.0415560],
        [0.0556434, -0.2040259, 1.0572252],
    ]
)

#: Color temperatures the Planckian-locus approximation below covers (Kim et al. 2002).
CCT_RANGE_K = (1667.0, 25000.0)
#: Locus sampling step in mired (1e6 / K): 1 mired is ~40 K at 6500 K.
_MIRED_STEP = 0.5


def linear_to_srgb(linear: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
    """The sRGB transfer curve, [0, 1] in and out (values outside are clipped)."""
    v = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)


def srgb_to_linear(
    encoded: npt.ArrayLike, *, dtype: type[np.floating] = np.float64
) -> npt.NDArray[np.floating]:
    """Inverse of :func:`linear_to_srgb`: linear light of sRGB values in [0, 1] (values
    outside are clipped), computed in ``dtype``."""
    s = np.clip(np.asarray(encoded, dtype=dtype), 0.0, 1.0)
    return np.where(s <= 0.04045, s / 12.92, np.power((s + 0.055) / 1.055, 2.4))


def srgb8_to_linear(levels: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """Float32 linear light in [0, 1] of 8-bit sRGB levels in [0, 255] (any float or int
    dtype): :func:`srgb_to_linear` of ``levels / 255``."""
    encoded = np.asarray(levels, dtype=np.float32) / np.float32(255.0)
    return srgb_to_linear(encoded, dtype=np.float32).astype(np.float32)


#: :func:`srgb8_to_linear` of every 8-bit level.
SRGB_TABLE = srgb8_to_linear(np.arange(256))


def luminance(rgb: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Relative luminance Y in [0, 1] of (..., 3) sRGB values in [0, 255] (float allowed)."""
    return (srgb8_to_linear(rgb) @ LUMINANCE_WEIGHTS.astype(np.float32)).astype(np.float32)


def lightness(y: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """CIE L* in [0, 100] of relative luminance ``y`` (1 = white)."""
    return (116.0 * _lab_f(np.asarray(y, dtype=np.float32)) - 16.0).astype(np.float32)


def luminance_of_lightness(lightness_: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Inverse of :func:`lightness`: relative luminance of L* values."""
    f = (np.asarray(lightness_, dtype=np.float32) + 16.0) / 116.0
    delta = 6.0 / 29.0
    return np.where(f > delta, f**3, 3 * delta**2 * (f - 4.0 / 29.0)).astype(np.float32)


def luminance_image(rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
    """(H, W) float32 relative luminance of an (H, W, 3) uint8 sRGB image (OpenCV, fast)."""
    linear = cv2.LUT(rgb, SRGB_TABLE.reshape(1, 256, 1))
    y = cv2.transform(linear, LUMINANCE_WEIGHTS.astype(np.float32).reshape(1, 3))
    return cast("npt.NDArray[np.float32]", y)


def srgb_to_lab(rgb: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """CIELAB (..., 3) float32 (L* in [0, 100]) of sRGB (..., 3) values in [0, 255], D65."""
    xyz = srgb8_to_linear(rgb) @ (RGB_TO_XYZ / D65_WHITE[:, None]).T.astype(np.float32)
    fx, fy, fz = np.moveaxis(_lab_f(xyz), -1, 0)
    return np.stack([116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)], axis=-1).astype(
        np.float32
    )


def _lab_f(t: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    delta = 6.0 / 29.0
    return np.where(t > delta**3, np.cbrt(t), t / (3 * delta**2) + 4.0 / 29.0).astype(np.float32)


def planckian_xy(cct_k: float) -> tuple[float, float]:
    """CIE 1931 chromaticity of a blackbody at ``cct_k`` kelvin (cubic spline fit of Kim et al.)."""
    t = float(cct_k)
    if not CCT_RANGE_K[0] <= t <= CCT_RANGE_K[1]:
        msg = f"color temperature {t} K outside {CCT_RANGE_K[0]:.0f}-{CCT_RANGE_K[1]:.0f} K"
        raise ValueError(msg)
    if t <= 4000.0:
        x = -0.2661239e9 / t**3 - 0.2343589e6 / t**2 + 0.8776956e3 / t + 0.179910
    else:
        x = -3.0258469e9 / t**3 + 2.1070379e6 / t**2 + 0.2226347e3 / t + 0.240390
    if t <= 2222.0:
        y = -1.1063814 * x**3 - 1.34811020 * x**2 + 2.18555832 * x - 0.20219683
    elif t <= 4000.0:
        y = -0.9549476 * x**3 - 1.37418593 * x**2 + 2.09137015 * x - 0.16748867
    else:
        y = 3.0817580 * x**3 - 5.87338670 * x**2 + 3.75112997 * x - 0.37001483
    return x, y


def cct_to_rgb(cct_k: float) -> npt.NDArray[np.float64]:
    """Linear sRGB (3,) of a blackbody at ``cct_k`` kelvin, largest channel 1, none negative."""
    x, y = planckian_xy(cct_k)
    xyz = np.array([x / y, 1.0, (1.0 - x - y) / y])
    rgb = np.clip(XYZ_TO_RGB @ xyz, 0.0, None)
    return rgb / rgb.max()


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
    query = _uv(xy.reshape(-1, 2))
    known = np.all(np.isfinite(query), axis=1)
    query = np.where(known[:, None], query, locus[0])
    # The locus is smooth and sampled far finer than it bends, so the foot point nearest a
    # query lies on one of the two segments beside its nearest vertex: projected on those
    # alone, not on all of them (a frame path's colors, every frame).
    vertex = np.argmin(((query[:, None, :] - locus) ** 2).sum(axis=2), axis=1)
    first = np.clip(vertex[:, None] + np.array([-1, 0]), 0, len(locus) - 2)  # (Q, 2)
    start = locus[first]
    segment = locus[first + 1] - start
    along = np.einsum("qsc,qsc->qs", query[:, None, :] - start, segment)
    t = np.clip(along / np.einsum("qsc,qsc->qs", segment, segment), 0.0, 1.0)
    distance = ((start + t[..., None] * segment - query[:, None, :]) ** 2).sum(axis=2)
    nearest = np.argmin(distance, axis=1)
    rows = np.arange(len(nearest))
    kelvin = 1e6 / (mired[first[rows, nearest]] + t[rows, nearest] * _MIRED_STEP)
    kelvin[~known] = np.nan
    return kelvin.reshape(xy.shape[:-1])


def rgb_to_cct(rgb: npt.ArrayLike) -> Array:
    """CCT in kelvin (...,) of (..., 3) linear sRGB colors (NaN for black)."""
    return xy_to_cct(rgb_to_xy(rgb))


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
