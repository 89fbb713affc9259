"""Light colours and the sRGB transfer curve of the synthetic camera.

Colours are linear sRGB (Rec. 709 primaries, D65 white); a light's colour is scaled so that
its largest channel is 1, which keeps "intensity" a plain scalar.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

#: Colour temperatures the Planckian-locus approximation below covers (Kim et al. 2002).
CCT_RANGE_K = (1667.0, 25000.0)

#: CIE XYZ to linear sRGB (IEC 61966-2-1).
_XYZ_TO_RGB = np.array(
    [
        [3.2404542, -1.5371385, -0.4985314],
        [-0.9692660, 1.8760108, 0.0415560],
        [0.0556434, -0.2040259, 1.0572252],
    ]
)


def planckian_xy(cct_k: float) -> tuple[float, float]:
    """CIE 1931 chromaticity of a blackbody at ``cct_k`` kelvin (cubic spline fit of Kim et al.)."""
    t = float(cct_k)
    if not CCT_RANGE_K[0] <= t <= CCT_RANGE_K[1]:
        msg = f"colour temperature {t} K outside {CCT_RANGE_K[0]:.0f}-{CCT_RANGE_K[1]:.0f} K"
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
    rgb = np.clip(_XYZ_TO_RGB @ xyz, 0.0, None)
    return rgb / rgb.max()


def linear_to_srgb(linear: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
    """The sRGB transfer curve, [0, 1] in and out (values outside are clipped)."""
    v = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)


def srgb_to_linear(encoded: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
    """Inverse of :func:`linear_to_srgb`."""
    s = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(s <= 0.04045, s / 12.92, np.power((s + 0.055) / 1.055, 2.4))
