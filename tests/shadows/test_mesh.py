from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from lightest.camera import pixel_rays
from lightest.interfaces import Intrinsics
from lightest.shadows import Mesh, occluder_mesh

if TYPE_CHECKING:
    from conftest import Scene

# Camera looking straight down at a table 1 m away: n . x + d = 0 with n toward the camera.
NORMAL = np.array([0.0, 0.0, -1.0])
OFFSET = 1.0
CAMERA = Intrinsics(16, 16, 16.0, 16.0, 7.5, 7.5)


def _points(depth: np.ndarray) -> np.ndarray:
    return (pixel_rays(CAMERA) * depth[..., None]).astype(np.float32)


def _heights(mesh: Mesh) -> np.ndarray:
    return mesh.vertices.astype(np.float64) @ NORMAL + OFFSET


def _edge_counts(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    edges = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(edges, axis=0, return_counts=True)


def _unpaired_edges(mesh: Mesh) -> np.ndarray:
    """Directed edges whose reverse no face runs along; a repeated direction counts twice."""
    directed = mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    code = directed[:, 0] * len(mesh.vertices) + directed[:, 1]
    reverse = directed[:, 1] * len(mesh.vertices) + directed[:, 0]
    values, counts = np.unique(code, return_counts=True)
    repeated = np.isin(code, values[counts > 1])
    return directed[repeated | ~np.isin(reverse, code)]


def test_flat_patch_becomes_a_box_open_at_the_bottom() -> None:
    depth = np.ones((16, 16))
    depth[4:12, 4:12] = 0.8  # an 8 x 8 pixel top 0.2 m above the table
    mask = depth < 1.0
    mesh = occluder_mesh(_points(depth), np.ones_like(mask), mask, NORMAL, OFFSET, step=1)
    heights = _heights(mesh)
    # 64 top vertices plus a foot under each of the 28 on the rim.
    assert len(mesh.vertices) == 64 + 28
    assert np.isclose(heights, 0.2, atol=1e-6).sum() == 64
    assert np.isclose(heights, 0.0, atol=1e-6).sum() == 28
    # 7 x 7 cells of two triangles, and a two-triangle wall under each of the 28 rim edges.
    assert len(mesh.faces) == 98 + 56
    edges, counts = _edge_counts(mesh)
    assert set(counts.tolist()) == {1, 2}
    # The only open edges are the feet of the walls, on the table.
    assert np.allclose(heights[edges[counts == 1]], 0.0, atol=1e-6)
    # Seen from above, the camera sees none of the walls: they stay upright.
    seen = occluder_mesh(
        _points(depth), np.ones_like(mask), mask, NORMAL, OFFSET, camera=CAMERA, step=1
    )
    assert np.array_equal(seen.vertices, mesh.vertices)


def test_no_triangle_across_a_depth_jump() -> None:
    depth = np.ones((16, 16))
    depth[2:14, 2:8] = 0.8
    depth[2:14, 8:14] = 0.5  # touching in the image, 0.3 m apart in depth
    mask = depth < 1.0
    mesh = occluder_mesh(_points(depth), np.ones_like(mask), mask, NORMAL, OFFSET, step=1)
    top = _heights(mesh)[mesh.faces]
    levels = np.round(top, 3)
    mixed = [set(row) - {0.0} for row in levels.tolist()]
    assert all(len(level) <= 1 for level in mixed)
    assert {0.2, 0.5} <= set(levels.ravel().tolist())
    # Each side is its own solid: walls on both sides of the jump.
    wall_heights = {
        max(row) for row, level in zip(levels.tolist(), mixed, strict=True) if 0.0 in row
    }
    assert wall_heights == {0.2, 0.5}


@pytest.mark.parametrize(("degrees", "connected"), [(70.0, True), (85.0, False)])
def test_steep_surfaces_connect_up_to_max_slope(degrees: float, connected: bool) -> None:
    # A ramp at ``degrees`` to the image plane: depth shrinks by tan(angle) pixel widths a pixel.
    camera = Intrinsics(16, 16, 64.0, 64.0, 7.5, 7.5)
    depth = np.tile(0.9 * (1 - np.tan(np.radians(degrees)) / 64.0) ** np.arange(16), (16, 1))
    points = (pixel_rays(camera) * depth[..., None]).astype(np.float32)
    mask = np.ones((16, 16), bool)
    mesh = occluder_mesh(points, mask, mask, NORMAL, OFFSET, step=1, max_slope=6.0)
    top = int(np.sum(_heights(mesh)[mesh.faces].min(axis=1) > 0))
    assert top == (2 * 15 * 15 if connected else 0)


def test_r200_noise_does_not_break_smooth_surfaces() -> None:
    rng = np.random.default_rng(0)
    shape = (64, 64)
    camera = Intrinsics(64, 64, 64.0, 64.0, 31.5, 31.5)
    depth = 1.4 + 0.003 * 1.4**2 * rng.standard_normal(shape)
    points = (pixel_rays(camera) * depth[..., None]).astype(np.float32)
    mask = np.ones(shape, bool)
    mesh = occluder_mesh(points, mask, mask, (0, 0, -1.0), 1.6, step=2)
    top = (mesh.vertices @ np.array([0, 0, -1.0]) + 1.6)[mesh.faces].min(axis=1) > 0.05
    assert top.sum() >= 0.99 * 2 * 31 * 31


def test_invalid_points_below_plane_and_step() -> None:
    depth = np.ones((16, 16))
    depth[2:14, 2:14] = 0.9
    depth[5, 5] = 1.05  # 5 cm under the table: lifted onto it
    valid = np.ones((16, 16), bool)
    valid[8, 8] = False  # no depth: no vertex
    points = _points(depth)
    points[8, 8] = np.nan
    mask = depth != 1.0
    mesh = occluder_mesh(points, valid, mask, NORMAL, OFFSET, step=1)
    assert _heights(mesh).min() > -1e-6
    assert np.isfinite(mesh.vertices).all()
    assert not np.any(np.all(np.isclose(mesh.vertices, points[8, 8]), axis=1))
    coarse = occluder_mesh(points, valid, mask, NORMAL, OFFSET, step=2)
    assert len(coarse.faces) < len(mesh.faces) / 3


def test_scene_mesh_is_closed_down_to_the_plane(scene: Scene) -> None:
    mesh = occluder_mesh(
        scene.points,
        scene.valid,
        scene.occluder_mask,
        scene.normal,
        scene.offset,
        camera=scene.intrinsics,
    )
    assert mesh.vertices.dtype == np.float32 and mesh.faces.dtype == np.int32
    heights = mesh.vertices.astype(np.float64) @ scene.normal + scene.offset
    assert heights.min() > -1e-5
    edges, counts = _edge_counts(mesh)
    assert np.abs(heights[edges[counts == 1]]).max() < 1e-5
    # Oriented alike: every edge off the plane is run once each way, by its two faces.
    assert mesh.closed
    assert np.abs(heights[_unpaired_edges(mesh)]).max() < 1e-5
    # The objects are 6-25 cm tall.
    assert 0.2 < heights.max() < 0.26


def test_shape_mismatch_raises() -> None:
    points = np.zeros((4, 4, 3), np.float32)
    with pytest.raises(ValueError, match="do not match"):
        occluder_mesh(points, np.ones((4, 5), bool), np.ones((4, 4), bool), NORMAL, OFFSET)


def test_specks_are_dropped_objects_kept() -> None:
    # A flying-pixel speck beside an object would become a pillar casting a long shadow.
    depth = np.ones((16, 16))
    depth[2:10, 2:10] = 0.8  # an 8 x 8 object top: 98 faces
    depth[12:14, 12:14] = 0.75  # a 2 x 2 speck: 2 faces
    mask = depth < 1.0
    mesh = occluder_mesh(_points(depth), np.ones_like(mask), mask, NORMAL, OFFSET, step=1)
    heights = _heights(mesh)
    assert np.isclose(heights, 0.2, atol=1e-6).sum() == 64
    assert not np.isclose(heights, 0.25, atol=1e-6).any()
    kept = occluder_mesh(
        _points(depth), np.ones_like(mask), mask, NORMAL, OFFSET, step=1, min_faces=1
    )
    assert np.isclose(_heights(kept), 0.25, atol=1e-6).sum() == 4
