"""Analytic table-top scenes: exact depth by ray casting, then R200-like noise and defects."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import pytest

from lightest.camera import pixel_rays
from lightest.interfaces import Intrinsics

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt


@dataclass(frozen=True)
class TableScene:
    """A camera ``height`` m above a table, pitched down by ``pitch`` degrees.

    ``depth``: (H, W) float32 metres with noise/defects (NaN holes); ``labels``: truth label
    per pixel; ``normal``/``offset``: the table plane in the camera frame (normal to camera).
    """

    #: Labels of the truth map.
    TABLE: ClassVar[int] = 1
    BOX: ClassVar[int] = 2
    FLOOR: ClassVar[int] = 3
    WALL: ClassVar[int] = 4

    intrinsics: Intrinsics
    depth: npt.NDArray[np.float32]
    labels: npt.NDArray[np.uint8]
    normal: npt.NDArray[np.float64]
    offset: float


def table_scene(
    width: int = 160,
    *,
    pitch: float = 40.0,
    height: float = 1.0,
    roll: float = 4.0,
    noise: float = 0.003,
    holes: float = 0.02,
    flying: bool = True,
    rng: np.random.Generator | int = 1,
) -> TableScene:
    """Table (1.6 x 1.2 m) with a 0.25 m box on it, the floor 0.7 m below, a wall behind."""
    rng = np.random.default_rng(rng)
    scale = width / 160
    intr = Intrinsics(
        width=width,
        height=round(120 * scale),
        fx=150.0 * scale,
        fy=150.0 * scale,
        cx=(width - 1) / 2,
        cy=(round(120 * scale) - 1) / 2,
    )
    a, b = math.radians(pitch), math.radians(roll)
    up = np.array([0.0, -math.cos(a), -math.sin(a)])
    rot_roll = np.array([[math.cos(b), -math.sin(b), 0], [math.sin(b), math.cos(b), 0], [0, 0, 1]])
    up = rot_roll @ up
    # Plane frame: z up (the table normal), y along the viewing direction on the table.
    forward = np.array([0.0, 0.0, 1.0]) - up[2] * up
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    rotation = np.stack([right, forward, up], axis=1)  # plane -> camera
    origin = -height * up + 1.2 * forward  # table centre, in camera coordinates
    rays = pixel_rays(intr).reshape(-1, 3).astype(np.float64)
    d = rays @ rotation  # ray directions in the plane frame
    o = rotation.T @ (-origin)  # camera centre in the plane frame
    best = np.full(len(d), np.inf)
    labels = np.zeros(len(d), dtype=np.uint8)

    def offer(t: npt.NDArray[np.float64], ok: npt.NDArray[np.bool_], label: int) -> None:
        take = ok & (t > 0) & (t < best)
        best[take] = t[take]
        labels[take] = label

    with np.errstate(divide="ignore", invalid="ignore"):
        surfaces = ((0.0, TableScene.TABLE, (0.8, 0.6)), (-0.7, TableScene.FLOOR, (50.0, 50.0)))
        for level, label, half in surfaces:
            t = (level - o[2]) / d[:, 2]
            hit = o + t[:, None] * d
            offer(t, (np.abs(hit[:, 0]) <= half[0]) & (np.abs(hit[:, 1]) <= half[1]), label)
        t = (1.0 - o[1]) / d[:, 1]
        offer(t, np.isfinite(t), TableScene.WALL)
        lo, hi = np.array([-0.35, -0.25, 0.0]), np.array([-0.05, 0.05, 0.25])
        t0, t1 = (lo - o) / d, (hi - o) / d
        t_near = np.minimum(t0, t1).max(axis=1)
        t_far = np.maximum(t0, t1).min(axis=1)
        offer(t_near, t_near <= t_far, TableScene.BOX)
    # Depth is the z of the hit; the rays have unit z.
    depth = best.reshape(intr.height, intr.width).astype(np.float32)
    labels = labels.reshape(intr.height, intr.width)
    depth += (noise * depth**2 * rng.standard_normal(depth.shape)).astype(np.float32)
    if flying:
        # Mixed pixels straddling depth edges, as stereo matchers produce.
        edge = np.zeros_like(labels, dtype=bool)
        edge[:, 1:] |= labels[:, 1:] != labels[:, :-1]
        edge[1:] |= labels[1:] != labels[:-1]
        mix = rng.uniform(0.2, 0.8, size=depth.shape).astype(np.float32)
        shifted = np.roll(depth, 1, axis=1)
        depth = np.where(edge, mix * depth + (1 - mix) * shifted, depth)
    depth[rng.random(depth.shape) < holes] = np.nan
    depth[depth > 6.0] = np.nan  # beyond the R200 range
    return TableScene(intr, depth, labels, up, height)


@pytest.fixture
def make_table_scene() -> Callable[..., TableScene]:
    """The :func:`table_scene` factory (test modules cannot import conftest)."""
    return table_scene
