"""Analytic shadowed textures with exact shadow masks, and the geometry they lie on."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pytest

from lightest.geometry import Plane, SceneGeometry, organized_normals, organized_points
from lightest.interfaces import Intrinsics

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt


def encode(
    linear: npt.NDArray[np.floating], rng: np.random.Generator, noise: float = 1.0
) -> npt.NDArray[np.uint8]:
    """Linear light (clipped to [0, 1]) as noisy 8-bit sRGB."""
    v = np.clip(linear, 0.0, 1.0)
    s = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055) * 255
    return np.clip(np.rint(s + noise * rng.standard_normal(s.shape)), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class ShadowScene:
    """A fronto-parallel textured plane 1 m away with a box and its cast shadow.

    ``albedo``: (H, W, 3) linear; ``shadow``: truth (H, W) bool on the plane; ``lonely``:
    the plane pixels of the random-color patch; ``irradiance``:
    (H, W) truth ratio to fully lit (1 lit, ``ambient`` in the umbra).
    """

    geometry: SceneGeometry
    albedo: npt.NDArray[np.float64]
    shadow: npt.NDArray[np.bool_]
    lonely: npt.NDArray[np.bool_]
    irradiance: npt.NDArray[np.float64]
    ambient: float

    def frame(
        self, gain: float = 1.0, *, rng: np.random.Generator, noise: float = 1.0
    ) -> npt.NDArray[np.uint8]:
        """(H, W, 3) uint8: lit by ambient plus a light the box shadows, times ``gain``."""
        light = 0.55 * self.irradiance[..., None]
        return encode(gain * self.albedo * light, rng, noise)

    def reference(self, frames: int = 8, *, rng: np.random.Generator) -> npt.NDArray[np.floating]:
        """Mean of ``frames`` shadowless (ambient only) frames, float32 sRGB in [0, 255]."""
        shots = [encode(0.5 * self.albedo, rng).astype(np.float32) for _ in range(frames)]
        return np.mean(shots, axis=0)


def shadow_scene(
    width: int = 160,
    *,
    ambient: float = 0.35,
    tiles: int = 8,
    lonely: bool = False,
    rng: np.random.Generator | int = 3,
) -> ShadowScene:
    """``tiles`` x ``tiles`` random albedo patches (a few shared colors), a box, a shadow.

    ``lonely``: a patch of random colors, one per 2x2 block (a half-resolution pixel), none
    found elsewhere, straddles the shadow's lower edge.
    """
    rng = np.random.default_rng(rng)
    height = width * 3 // 4
    intr = Intrinsics(width, height, width, width, (width - 1) / 2, (height - 1) / 2)
    v, u = np.mgrid[0:height, 0:width] / width
    palette = rng.uniform(0.15, 0.9, size=(5, 3))
    tile = (np.floor(v * tiles) * tiles + np.floor(u * tiles)).astype(int)
    albedo = palette[rng.integers(0, len(palette), size=tiles * tiles)][tile]
    background = v < 0.08
    box = (u > 0.30) & (u < 0.45) & (v > 0.35) & (v < 0.55)
    # The light is up-left: the shadow extends down-right of the box.
    shadow = (u > 0.36) & (u < 0.62) & (v > 0.45) & (v < 0.70) & ~box
    albedo[box] = (0.7, 0.2, 0.2)
    if lonely:
        patch = (u > 0.45) & (u < 0.58) & (v > 0.60) & (v < 0.74)
        blocks = rng.uniform(0.05, 0.95, size=(height // 2 + 1, width // 2 + 1, 3))
        albedo[patch] = blocks.repeat(2, 0).repeat(2, 1)[:height, :width][patch]
    plane = ~background & ~box
    irradiance = np.where(shadow, ambient, 1.0)
    depth = np.ones((height, width), np.float32)
    points = organized_points(depth, intr)
    geometry = SceneGeometry(
        plane=Plane(np.array([0.0, 0.0, -1.0]), 1.0, plane, np.array([0.0, 0.0, 1.0])),
        occluders=box,
        background=background,
        points=points,
        normals=organized_normals(points),
        intrinsics=intr,
    )
    lonely_mask = plane & (patch if lonely else np.zeros_like(plane))
    return ShadowScene(geometry, albedo, shadow & plane, lonely_mask, irradiance, ambient)


@pytest.fixture
def make_shadow_scene() -> Callable[..., ShadowScene]:
    """The :func:`shadow_scene` factory (test modules cannot import conftest)."""
    return shadow_scene
