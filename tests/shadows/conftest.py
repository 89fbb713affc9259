"""A table-top scene rendered to depth, and the Open3D ray-casting oracle of shadow maps."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import open3d as o3d
import pytest

from lightest.interfaces import Intrinsics

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    from lightest.shadows import Mesh

#: Shadow rays start this far above the plane, clear of faces lying on it (metres).
RAY_LIFT = 1e-5


@dataclass(frozen=True)
class Scene:
    """Depth of a table seen obliquely, with two boxes, a sphere and a cylinder on it.

    ``objects``: the true occluders, closed triangle meshes in the camera frame.
    """

    intrinsics: Intrinsics
    depth: npt.NDArray[np.float32]
    points: npt.NDArray[np.float32]
    valid: npt.NDArray[np.bool_]
    plane_mask: npt.NDArray[np.bool_]
    occluder_mask: npt.NDArray[np.bool_]
    normal: npt.NDArray[np.float64]
    offset: float
    centroid: npt.NDArray[np.float64]
    objects: o3d.geometry.TriangleMesh


def _camera_pose() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """World-to-camera rotation and the camera centre; world z up, table at z = 0."""
    eye = np.array([0.0, -0.9, 0.8])
    forward = np.array([0.0, 0.15, 0.0]) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward]), eye


def _objects() -> o3d.geometry.TriangleMesh:
    """The occluders in world coordinates (metres), resting on z = 0."""
    box = o3d.geometry.TriangleMesh.create_box(0.16, 0.12, 0.2)
    box.rotate(o3d.geometry.get_rotation_matrix_from_xyz((0, 0, 0.4)), center=(0, 0, 0))
    box.translate((-0.3, 0.05, 0.0))
    flat = o3d.geometry.TriangleMesh.create_box(0.22, 0.1, 0.06)
    flat.translate((0.12, -0.25, 0.0))
    sphere = o3d.geometry.TriangleMesh.create_sphere(0.07, resolution=40)
    sphere.translate((0.05, 0.2, 0.07))
    cylinder = o3d.geometry.TriangleMesh.create_cylinder(0.05, 0.25, resolution=48, split=1)
    cylinder.translate((0.3, 0.1, 0.125))
    return box + flat + sphere + cylinder


def make_scene(width: int = 320, height: int = 240) -> Scene:
    intrinsics = Intrinsics(
        width, height, 0.9 * width, 0.9 * width, (width - 1) / 2, (height - 1) / 2 + 3
    )
    rotation, eye = _camera_pose()
    objects = _objects()
    objects.rotate(rotation, center=(0, 0, 0))
    objects.translate(-rotation @ eye)
    table = o3d.geometry.TriangleMesh()
    corners = np.array([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], dtype=np.float64)
    table.vertices = o3d.utility.Vector3dVector((corners - eye) @ rotation.T)
    table.triangles = o3d.utility.Vector3iVector(np.array([[0, 1, 2], [0, 2, 3]]))
    scene = o3d.t.geometry.RaycastingScene()
    table_id = scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(table))
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(objects))
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    rays = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)],
        axis=-1,
    )
    hits = scene.cast_rays(
        o3d.core.Tensor(np.concatenate([np.zeros_like(rays), rays], axis=-1).astype(np.float32))
    )
    depth = hits["t_hit"].numpy().astype(np.float32)
    ids = hits["geometry_ids"].numpy()
    valid = np.isfinite(depth)
    normal = rotation @ np.array([0.0, 0.0, 1.0])
    offset = float(-normal @ (-rotation @ eye))
    points = np.where(valid[..., None], rays * depth[..., None], np.nan).astype(np.float32)
    plane_mask = valid & (ids == table_id)
    return Scene(
        intrinsics=intrinsics,
        depth=np.where(valid, depth, 0.0).astype(np.float32),
        points=points,
        valid=valid,
        plane_mask=plane_mask,
        occluder_mask=valid & (ids != table_id),
        normal=normal,
        offset=offset,
        centroid=points[plane_mask].mean(axis=0, dtype=np.float64),
        objects=objects,
    )


def raycast_visibility(
    triangles: Mesh | o3d.geometry.TriangleMesh,
    normal: npt.NDArray[np.float64],
    points: npt.NDArray[np.float32],
    lights: npt.NDArray[np.floating],
) -> npt.NDArray[np.uint8]:
    """(M, N) visibility by Open3D shadow rays from each plane point to each light."""
    scene = o3d.t.geometry.RaycastingScene()
    if isinstance(triangles, o3d.geometry.TriangleMesh):
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(triangles))
    else:
        scene.add_triangles(
            o3d.core.Tensor(triangles.vertices), o3d.core.Tensor(triangles.faces.astype(np.uint32))
        )
    origins = points.astype(np.float64) + RAY_LIFT * normal
    lights = np.asarray(lights, dtype=np.float64)
    rays = np.empty((len(lights), len(points), 6), dtype=np.float32)
    rays[..., :3] = origins
    rays[..., 3:] = lights[:, None, :] - origins
    occluded = scene.test_occlusions(o3d.core.Tensor(rays), tnear=0.0, tfar=1.0).numpy()
    return (~occluded).astype(np.uint8)


@pytest.fixture(scope="session")
def scene() -> Scene:
    return make_scene()


@pytest.fixture(scope="session")
def oracle() -> Callable[..., npt.NDArray[np.uint8]]:
    return raycast_visibility
