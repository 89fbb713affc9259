"""Main-plane detection on analytic table scenes with R200-like noise, holes and flying pixels,
and on synthetic recordings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from lightest.geometry import (
    GeometryError,
    Plane,
    average_depth,
    organized_normals,
    organized_points,
    scene_geometry,
)
from lightest.geometry.plane import fit_plane, grow_regions, ransac_plane
from lightest.recordings import DepthRegistration
from lightest.synth import PRESETS, Renderer, generate_scene


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, abs(float(np.dot(a, b))))))


@pytest.mark.parametrize(("width", "pitch", "roll"), [(160, 40.0, 4.0), (320, 55.0, -3.0)])
def test_main_plane_of_noisy_table(make_table_scene, width: int, pitch: float, roll: float) -> None:
    scene = make_table_scene(width, pitch=pitch, roll=roll, rng=width)
    geometry = scene_geometry(scene.depth, scene.intrinsics)
    plane, labels = geometry.plane, scene.labels
    table = labels == scene.TABLE
    assert (plane.inliers & table).sum() / table.sum() >= 0.98
    assert angle_deg(plane.normal, scene.normal) < 1.0
    assert np.dot(plane.normal, scene.normal) > 0  # towards the camera
    assert plane.offset == pytest.approx(scene.offset, abs=0.01)
    box = labels == scene.BOX
    assert (geometry.occluders & box).sum() / box.sum() >= 0.9
    # The wall meets the table's extension and the floor is parallel to it: neither joins it.
    for other in (scene.FLOOR, scene.WALL):
        assert (plane.inliers & (labels == other)).sum() <= 0.01 * (labels == other).sum()
        assert (geometry.occluders & (labels == other)).sum() <= 0.01 * (labels == other).sum()
    masks = np.stack([plane.inliers, geometry.occluders, geometry.background])
    assert (masks.sum(axis=0) == 1).all()


def test_plane_frame_is_right_handed_on_the_plane(make_table_scene) -> None:
    scene = make_table_scene(160, rng=5)
    plane = scene_geometry(scene.depth, scene.intrinsics).plane
    frame = plane.frame
    r = frame.rotation
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r[:, 2], plane.normal)
    assert r[0, 0] > 0  # x follows the camera's x
    assert r[:, 0] @ plane.normal == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(frame.translation, plane.centroid)
    assert plane.signed_distance(plane.centroid) == pytest.approx(0.0, abs=2e-3)
    assert plane.signed_distance(np.zeros(3)) == pytest.approx(plane.offset) and plane.offset > 0


def test_holes_in_the_table_are_filled_but_no_surface_is_background(make_table_scene) -> None:
    scene = make_table_scene(160, holes=0.0, flying=False, noise=0.001, rng=2)
    depth = scene.depth.copy()
    depth[40:46, 60:70] = np.nan  # a hole in the table
    depth[scene.labels == scene.WALL] = np.nan  # out of range: no surface there
    geometry = scene_geometry(depth, scene.intrinsics)
    assert geometry.plane.inliers[40:46, 60:70][scene.labels[40:46, 60:70] == scene.TABLE].all()
    wall = scene.labels == scene.WALL
    assert geometry.background[wall].mean() > 0.95


def test_normals_exact_on_a_plane(make_table_scene) -> None:
    scene = make_table_scene(160, noise=0.0, holes=0.0, flying=False)
    points = organized_points(scene.depth, scene.intrinsics)
    normals = organized_normals(points)
    table = scene.labels == scene.TABLE
    # Away from the table's edges and the image border, where the windows see no table.
    inner = ndimage.binary_erosion(table, np.ones((3, 3)), iterations=5, border_value=0)
    cosine = normals[inner] @ scene.normal
    assert np.degrees(np.arccos(np.clip(cosine, -1, 1))).max() < 0.05  # float32 points


def test_region_growing_keeps_box_top_apart_from_table(make_table_scene) -> None:
    scene = make_table_scene(160, noise=0.0, holes=0.0, flying=False)
    points = organized_points(scene.depth, scene.intrinsics)
    labels = grow_regions(points, organized_normals(points))
    table = np.bincount(labels[(scene.labels == scene.TABLE) & (labels >= 0)]).argmax()
    box = labels[(scene.labels == scene.BOX) & (labels >= 0)]
    assert (box == table).mean() < 0.02


def test_ransac_plane_ignores_half_outliers() -> None:
    rng = np.random.default_rng(7)
    normal = np.array([0.1, -0.8, -0.5])
    normal /= np.linalg.norm(normal)
    uv = rng.uniform(-1, 1, size=(2000, 2))
    basis = np.linalg.svd(normal[None])[2][1:]
    on_plane = uv @ basis - 0.7 * normal
    outliers = rng.uniform([-1, -1, 0.5], [1, 1, 3.0], size=(2000, 3))
    found, offset = ransac_plane(np.vstack([on_plane, outliers]), rng=rng)
    # Outliers within the noise tolerance of the plane pull the refit slightly.
    assert angle_deg(found, normal) < 0.3
    assert abs(offset) == pytest.approx(0.7, abs=3e-3)
    least_squares, _ = fit_plane(on_plane)
    # The sine of the angle, not an arccos: near 0 arccos turns one rounding of the cosine
    # (1e-16) into 1e-8 rad, whatever the fit.
    assert np.linalg.norm(np.cross(least_squares, normal)) < 1e-12


@pytest.mark.parametrize(
    "make_depth",
    [
        lambda s: np.full_like(s.depth, np.nan),
        lambda s: np.zeros_like(s.depth),
        # A far wall: only a few scattered points left.
        lambda s: np.where(np.random.default_rng(0).random(s.depth.shape) < 0.01, 3.5, np.nan),
    ],
    ids=["nan", "zeros", "sparse"],
)
def test_no_plane_raises(make_table_scene, make_depth) -> None:
    scene = make_table_scene(160)
    with pytest.raises(GeometryError) as info:
        scene_geometry(make_depth(scene).astype(np.float32), scene.intrinsics)
    assert "\n" not in str(info.value)


def test_depth_of_another_size_raises(make_table_scene) -> None:
    scene = make_table_scene(160)
    with pytest.raises(GeometryError, match="does not match"):
        scene_geometry(scene.depth[:-1], scene.intrinsics)


def test_plane_is_frozen_and_read_only() -> None:
    plane = Plane(np.array([0.0, 0.0, -1.0]), 1.0, np.ones((2, 2), bool), np.zeros(3))
    with pytest.raises(AttributeError):
        plane.offset = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        plane.normal[0] = 1.0


# Photoreal synthetic R200 recordings (registered, noisy, with holes).
@pytest.mark.parametrize("seed", [0, 5])
def test_plane_of_synthetic_recording(seed: int) -> None:
    scene = generate_scene(PRESETS["default"].replace(scale=0.5), seed)
    renderer = Renderer(scene)
    register = DepthRegistration(
        scene.depth, scene.color, scene.depth_to_color, depth_units=scene.depth_units
    )
    start, stop = scene.reference_frames
    depths = [register(f.depth) for f, _ in zip(renderer.frames(), range(stop), strict=False)]
    geometry = scene_geometry(average_depth(depths[start:stop]), scene.color)
    plane = geometry.plane
    truth = renderer.labels == 0
    assert (plane.inliers & truth).sum() / truth.sum() >= 0.98
    normal = np.asarray(scene.plane.normal)
    assert math.degrees(math.acos(min(1.0, abs(float(plane.normal @ normal))))) < 1.0
    assert (plane.inliers & ~truth).sum() <= 0.05 * plane.inliers.sum()
    occluders = renderer.labels > 0
    assert (geometry.occluders & occluders).sum() >= 0.9 * occluders.sum()
