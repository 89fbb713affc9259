"""sRGB decoding, luminance and CIELAB (D65), as the ratio voting needs them.

Camera images are 8-bit sRGB; illumination ratios are physical only in linear light, so
everything starts by undoing the transfer curve (a 256-entry table for uint8 input).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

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


def srgb_to_linear(encoded: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Linear light in [0, 1] of sRGB values in [0, 255] (any float or int dtype)."""
    s = np.clip(np.asarray(encoded, dtype=np.float32) / np.float32(255.0), 0.0, 1.0)
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4).astype(np.float32)


#: :func:`srgb_to_linear` of every 8-bit level.
SRGB_TABLE = srgb_to_linear(np.arange(256))


def luminance(rgb: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Relative luminance Y in [0, 1] of (..., 3) sRGB values in [0, 255] (float allowed)."""
    return (srgb_to_linear(rgb) @ LUMINANCE_WEIGHTS.astype(np.float32)).astype(np.float32)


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
    return cv2.transform(linear, LUMINANCE_WEIGHTS.astype(np.float32).reshape(1, 3))


def srgb_to_lab(rgb: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """CIELAB (..., 3) float32 (L* in [0, 100]) of sRGB (..., 3) values in [0, 255], D65."""
    xyz = srgb_to_linear(rgb) @ (RGB_TO_XYZ / D65_WHITE[:, None]).T.astype(np.float32)
    fx, fy, fz = np.moveaxis(_lab_f(xyz), -1, 0)
    return np.stack([116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)], axis=-1).astype(
        np.float32
    )


def _lab_f(t: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    delta = 6.0 / 29.0
    return np.where(t > delta**3, np.cbrt(t), t / (3 * delta**2) + 4.0 / 29.0).astype(np.float32)
