"""Triangle meshes of the virtual objects, placed on the plane in the color camera frame.

A mesh is a triangle soup of (N, 3) float32 arrays (positions, normals, albedos), three rows
per triangle, so one draw call renders all objects of a scene. Object frames: z up along the
plane normal, the base at z = 0, centred on the object's (x, y).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

    from lightest.composite.scene import VirtualObject
    from lightest.interfaces import Extrinsics

#: Rings from pole to pole and segments around the axis of the round shapes.
RINGS = 24
SEGMENTS = 48


class TriangleSoup(NamedTuple):
    """The virtual objects as the compositor draws them: ``positions``, ``normals`` (unit)
    and ``albedos``, each (3T, 3) float32, three rows a triangle (the occluders' indexed
    mesh is :class:`lightest.shadows.Mesh`)."""

    positions: npt.NDArray[np.float32]
    normals: npt.NDArray[np.float32]
    albedos: npt.NDArray[np.float32]


def object_surface(obj: VirtualObject) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(3T, 3) positions and normals of ``obj`` in its own frame (base on z = 0)."""
    sx, sy, sz = obj.size
    if obj.shape == "box":
        return _box(np.array([sx, sy, sz]))
    radius = sx / 2
    # A capsule is a sphere cut at its equator, the halves pushed apart by the straight part.
    straight = sz - sx if obj.shape == "capsule" else 0.0
    return _round(radius, straight)


def scene_mesh(objects: Sequence[VirtualObject], plane_to_camera: Extrinsics) -> TriangleSoup:
    """All ``objects`` in the camera frame, standing on the plane whose frame is given."""
    parts = []
    for obj in objects:
        positions, normals = object_surface(obj)
        yaw = math.radians(obj.yaw_deg)
        turn = np.array(
            [[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1]]
        )
        rotation = plane_to_camera.rotation @ turn
        origin = plane_to_camera.apply(np.array([obj.position[0], obj.position[1], 0.0]))
        albedo = np.broadcast_to(np.asarray(obj.albedo), positions.shape)
        parts.append((positions @ rotation.T + origin, normals @ rotation.T, albedo))
    return TriangleSoup(
        *(np.concatenate(column).astype(np.float32) for column in zip(*parts, strict=True))
    )


def _box(size: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Two triangles per face, flat normals, wound counter-clockwise seen from outside."""
    positions, normals = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u, v = np.zeros(3), np.zeros(3)
            u[(axis + 1) % 3], v[(axis + 2) % 3] = 1.0, 1.0
            if sign < 0:
                u, v = v, u
            corners = [normal + a * u + b * v for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            for i in (0, 1, 2, 0, 2, 3):
                positions.append(corners[i] * size / 2 + [0.0, 0.0, size[2] / 2])
                normals.append(normal)
    return np.array(positions), np.array(normals)


def _round(
    radius: float, straight: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """A sphere of ``radius`` resting on z = 0, its upper half raised by ``straight``."""
    polar = np.linspace(-math.pi / 2, math.pi / 2, RINGS + 1)
    azimuth = np.linspace(0.0, 2 * math.pi, SEGMENTS + 1)
    p, a = np.meshgrid(polar, azimuth, indexing="ij")
    normals = np.stack([np.cos(p) * np.cos(a), np.cos(p) * np.sin(a), np.sin(p)], axis=-1)
    positions = radius * normals + [0.0, 0.0, radius]
    if straight > 0:
        # Duplicate the equator ring: the band between the copies is the straight side.
        equator = RINGS // 2
        normals = np.concatenate([normals[: equator + 1], normals[equator:]])
        positions = np.concatenate([positions[: equator + 1], positions[equator:]])
        positions[equator + 1 :, :, 2] += straight
    rows, cols = positions.shape[0] - 1, positions.shape[1] - 1
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    quad = [(r, c), (r, c + 1), (r + 1, c + 1), (r, c), (r + 1, c + 1), (r + 1, c)]
    index = np.stack([i * (cols + 1) + j for i, j in quad], axis=-1).reshape(-1)
    return positions.reshape(-1, 3)[index], normals.reshape(-1, 3)[index]
