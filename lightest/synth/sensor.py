"""The two imperfect sensors: an auto-exposed sRGB color camera and an R200-like depth camera.

Both take an exact image from :mod:`render` and add what real ones do: the color camera
encodes linear light as 8-bit sRGB with noise; the depth camera adds z²-growing noise, holes,
grazing-angle and stereo-occlusion dropouts and flying pixels, then quantizes to units.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np
from scipy import ndimage

from lightest.color import linear_to_srgb

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.synth.config import SceneConfig

#: Resolution of the linear-to-sRGB lookup table (16 bits, finer than any 8-bit step).
_LUT_SIZE = 1 << 16
_SRGB_LUT = (255.0 * linear_to_srgb(np.linspace(0.0, 1.0, _LUT_SIZE))).astype(np.float32)


def encode_color(
    linear: npt.NDArray[np.floating], rng: np.random.Generator, *, noise: float
) -> npt.NDArray[np.uint8]:
    """Linear sensor values (..., 3), clipped to [0, 1], as noisy 8-bit sRGB.

    ``noise``: Gaussian sigma in 8-bit levels, added after the transfer curve.
    """
    index = np.clip(linear, 0.0, 1.0) * np.float32(_LUT_SIZE - 1) + np.float32(0.5)
    encoded = _SRGB_LUT[index.astype(np.int32)]
    if noise > 0:
        encoded += rng.standard_normal(encoded.shape, dtype=np.float32) * np.float32(noise)
    return np.clip(np.rint(encoded), 0, 255).astype(np.uint8)


class DepthSensor:
    """Turns the exact depth of the depth camera into R200-like raw frames.

    ``z``: (H, W) exact depth (m) with 0 where no surface; ``cos_incidence``: (H, W) |cos| of
    the angle between view ray and surface normal; ``stereo_hidden``: (H, W) surface points
    the second IR imager cannot see. Static artefacts are decided once, the rest per frame.
    """

    def __init__(
        self,
        z: npt.NDArray[np.float64],
        cos_incidence: npt.NDArray[np.float64],
        stereo_hidden: npt.NDArray[np.bool_],
        config: SceneConfig,
        *,
        units: float,
    ) -> None:
        self.config = config
        self.units = units
        lo, hi = config.depth_range_m
        grazing = cos_incidence < np.cos(np.radians(config.depth_grazing_deg))
        valid = (z >= lo) & (z <= hi) & ~grazing & ~stereo_hidden
        self.z = np.where(valid, z, 0.0)
        self.valid = valid
        # Flying pixels mix the nearest and farthest valid depth of their 3x3 neighbourhood.
        near = ndimage.minimum_filter(np.where(valid, z, np.inf), size=3, mode="nearest")
        far = ndimage.maximum_filter(np.where(valid, z, -np.inf), size=3, mode="nearest")
        self.edges = valid & (far - near > np.maximum(0.03, 0.03 * z))
        self.near = np.where(self.edges, near, 0.0)
        self.far = np.where(self.edges, far, 0.0)

    def __call__(self, rng: np.random.Generator) -> npt.NDArray[np.uint16]:
        cfg = self.config
        z = self.z.copy()
        flying = self.edges & (rng.random(z.shape) < cfg.flying_pixels)
        mix = rng.random(z.shape)
        z[flying] = (self.near + mix * (self.far - self.near))[flying]
        z += rng.standard_normal(z.shape) * cfg.depth_noise * z * z
        holes = rng.random(z.shape) < cfg.depth_dropout
        holes |= self._blobs(rng)
        z[holes | ~self.valid] = 0.0
        raw = np.rint(z / self.units)
        return np.clip(raw, 0, np.iinfo(np.uint16).max).astype(np.uint16)

    def _blobs(self, rng: np.random.Generator) -> npt.NDArray[np.bool_]:
        """Elliptic holes, as where the R200's block matcher finds no texture."""
        h, w = self.z.shape
        mask = np.zeros((h, w), dtype=np.uint8)
        for _ in range(rng.poisson(self.config.depth_blobs)):
            centre = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            axes = tuple(int(a) for a in np.maximum(1, rng.uniform(2, 12, 2) * self.config.scale))
            cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        return mask.astype(bool)
