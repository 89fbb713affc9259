from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from lightest.interfaces import Intrinsics
from lightest.shadows import (
    Mesh,
    ShadowRenderer,
    candidate_lights,
    occluder_mesh,
    plane_samples,
    simplify_mesh,
)

if TYPE_CHECKING:
    from collections.abc import Callable

    from conftest import Scene

    from lightest.shadows import PlaneSamples

# Camera looking straight down at a table 1 m away (n toward the camera); on the table pixel
# (u, v) of a 16 x 16 image is x = (u - 7.5) / 16, y = (v - 7.5) / 16.
NORMAL = np.array([0.0, 0.0, -1.0])
OFFSET = 1.0


def _top_down(size: int) -> tuple[Intrinsics, np.ndarray]:
    camera = Intrinsics(size, size, float(size), float(size), (size - 1) / 2, (size - 1) / 2)
    samples = plane_samples(np.ones((size, size), bool), camera, NORMAL, OFFSET, factor=1)
    return camera, samples


def _inside(pixels: np.ndarray, triangle: np.ndarray) -> np.ndarray:
    """Whether (N, 2) points are inside a 2D triangle (3, 2), by the signs of edge functions."""
    signs = []
    for i in range(3):
        a, b = triangle[i], triangle[(i + 1) % 3]
        signs.append((b[0] - a[0]) * (pixels[:, 1] - a[1]) - (b[1] - a[1]) * (pixels[:, 0] - a[0]))
    signs = np.stack(signs)
    return np.all(signs > 0, axis=0) | np.all(signs < 0, axis=0)


def _segment_hits(origins: np.ndarray, light: np.ndarray, triangle: np.ndarray) -> np.ndarray:
    """Möller-Trumbore: whether segments origin -> light cross the triangle (3, 3)."""
    e1, e2 = triangle[1] - triangle[0], triangle[2] - triangle[0]
    direction = light - origins
    p = np.cross(direction, e2)
    det = p @ e1
    s = origins - triangle[0]
    u = np.sum(s * p, axis=1) / det
    q = np.cross(s, e1)
    v = np.sum(q * direction, axis=1) / det
    t = q @ e2 / det
    return (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1)


def test_single_triangle_footprint_by_hand() -> None:
    _, samples = _top_down(16)
    triangle = np.array([[-0.1, -0.1, 0.75], [0.15, -0.05, 0.75], [0.0, 0.2, 0.75]])
    light = np.array([0.02, -0.03, 0.5])
    with ShadowRenderer(
        Mesh(triangle.astype(np.float32), np.array([[0, 1, 2]], np.int32)), NORMAL, OFFSET, samples
    ) as renderer:
        shadow = 1 - renderer.render(light[None]).reshape(16, 16)
        assert renderer.error == "GL_NO_ERROR"
    # Light 0.5 m and triangle 0.25 m above the table: the shadow is the triangle scaled twice
    # about the light's foot, X = 2 P - L in table coordinates.
    footprint = 2 * triangle[:, :2] - light[:2]
    footprint_pixels = 16 * footprint + 7.5
    v, u = np.mgrid[0:16, 0:16]
    expected = _inside(np.stack([u.ravel(), v.ravel()], axis=1), footprint_pixels)
    assert shadow.sum() == expected.sum() > 20
    assert np.array_equal(shadow.ravel().astype(bool), expected)


def test_three_by_three_all_or_nothing() -> None:
    _, samples = _top_down(3)
    big = np.array([[-5.0, -5.0, 0.9], [5.0, -5.0, 0.9], [0.0, 5.0, 0.9]], np.float32)
    with ShadowRenderer(
        Mesh(big, np.array([[0, 1, 2]], np.int32)), NORMAL, OFFSET, samples
    ) as renderer:
        lights = [[0.0, 0.0, 0.5], [0.0, 0.0, 0.95]]  # above / below the triangle
        visibility = renderer.render(lights)
        assert renderer.error == "GL_NO_ERROR"
    assert visibility.shape == (2, 9)
    assert visibility[0].tolist() == [0] * 9
    assert visibility[1].tolist() == [1] * 9


def test_triangle_through_the_light_height_is_clipped() -> None:
    _, samples = _top_down(16)
    # A slanted triangle from 0.05 m to 0.6 m above the table; the light is 0.4 m up: only the
    # part below it casts a shadow, reaching past the image border.
    triangle = np.array([[-0.2, 0.05, 0.95], [0.2, 0.0, 0.95], [0.05, -0.1, 0.4]])
    light = np.array([0.01, -0.16, 0.6])
    with ShadowRenderer(
        Mesh(triangle.astype(np.float32), np.array([[0, 1, 2]], np.int32)), NORMAL, OFFSET, samples
    ) as renderer:
        shadow = renderer.render(light[None])[0] == 0
        assert renderer.error == "GL_NO_ERROR"
    expected = _segment_hits(samples.points.astype(np.float64), light, triangle)
    assert 20 < expected.sum() < 200
    assert np.array_equal(shadow, expected)


def test_random_triangles_match_the_oracle(oracle: Callable[..., np.ndarray]) -> None:
    rng = np.random.default_rng(3)
    _, samples = _top_down(16)
    count = 40
    centres = np.column_stack([rng.uniform(-0.4, 0.4, (count, 2)), rng.uniform(0.6, 0.97, count)])
    vertices = (centres[:, None, :] + rng.normal(0, 0.08, (count, 3, 3))).reshape(-1, 3)
    vertices[:, 2] = np.minimum(vertices[:, 2], 1.0)
    mesh = Mesh(vertices.astype(np.float32), np.arange(3 * count, dtype=np.int32).reshape(-1, 3))
    lights = np.column_stack([rng.uniform(-0.5, 0.5, (30, 2)), rng.uniform(0.2, 0.7, 30)])
    with ShadowRenderer(mesh, NORMAL, OFFSET, samples) as renderer:
        visibility = renderer.render(lights)
    expected = oracle(mesh, NORMAL, samples.points, lights)
    assert 0.1 < 1 - expected.mean() < 0.9
    assert np.count_nonzero(visibility != expected) <= 2


def _scene_mesh(scene: Scene, **options: object) -> Mesh:
    return occluder_mesh(
        scene.points, scene.valid, scene.occluder_mask, scene.normal, scene.offset, **options
    )


def _scene_samples(scene: Scene, factor: int = 2) -> PlaneSamples:
    return plane_samples(
        scene.plane_mask, scene.intrinsics, scene.normal, scene.offset, factor=factor
    )


def _render(mesh: Mesh, scene: Scene, samples: PlaneSamples, lights: np.ndarray) -> np.ndarray:
    """Visibility of ``samples`` from ``lights`` through a renderer opened for this call."""
    with ShadowRenderer(mesh, scene.normal, scene.offset, samples) as renderer:
        return renderer.render(lights)


def test_scene_matches_the_oracle(scene: Scene, oracle: Callable[..., np.ndarray]) -> None:
    mesh = _scene_mesh(scene, camera=scene.intrinsics)
    samples = _scene_samples(scene)
    lights = candidate_lights(scene.normal, scene.offset, scene.centroid, count=512)[::4]
    with ShadowRenderer(mesh, scene.normal, scene.offset, samples) as renderer:
        visibility = renderer.render(lights)
        assert renderer.error == "GL_NO_ERROR"
    assert visibility.shape == (128, len(samples))
    assert 0.03 < 1 - visibility.mean() < 0.3
    assert np.mean(visibility == oracle(mesh, scene.normal, samples.points, lights)) >= 0.99
    # Against the true, complete objects the solid mesh stays close; the bare visible surface
    # misses the shadows of the unseen backs.
    truth = oracle(scene.objects, scene.normal, samples.points, lights)
    assert np.mean(visibility == truth) >= 0.99
    top = mesh.faces[np.all(mesh.vertices[mesh.faces] @ scene.normal + scene.offset > 1e-4, 1)]
    bare = _render(Mesh(mesh.vertices, top), scene, samples, lights)
    assert np.mean(bare == truth) < np.mean(visibility == truth) - 0.005


def test_walls_the_camera_sees_through_overfill_less(
    scene: Scene, oracle: Callable[..., np.ndarray]
) -> None:
    samples = _scene_samples(scene)
    lights = candidate_lights(scene.normal, scene.offset, scene.centroid, count=512)[::4]
    truth = oracle(scene.objects, scene.normal, samples.points, lights)

    def errors(mesh: Mesh) -> tuple[float, float]:
        """Shares of (light, sample) pairs shadowed wrongly and lit wrongly."""
        shadowed = _render(mesh, scene, samples, lights) == 0
        return float(np.mean(shadowed & (truth == 1))), float(np.mean(~shadowed & (truth == 0)))

    # The camera sees the table under the sphere's lower half: walls dropped straight down
    # from its rim overfill there; along the camera rays they keep to what it cannot see.
    over_vertical, under_vertical = errors(_scene_mesh(scene))
    over, under = errors(_scene_mesh(scene, camera=scene.intrinsics))
    assert over < 0.5 * over_vertical
    assert under < under_vertical + 1e-4


def test_a_closed_mesh_culled_casts_the_two_sided_shadows(scene: Scene) -> None:
    mesh = _scene_mesh(scene, camera=scene.intrinsics)
    samples = _scene_samples(scene)
    lights = candidate_lights(scene.normal, scene.offset, scene.centroid, count=256)

    def render(mesh: Mesh) -> np.ndarray:
        return _render(mesh, scene, samples, lights)

    two_sided = render(mesh._replace(closed=False))
    assert np.array_equal(render(mesh), two_sided)
    # Decimation keeps the orientation (up to rare flipped faces).
    simple = simplify_mesh(mesh, max_faces=len(mesh.faces) // 4)
    assert simple.closed
    assert np.mean(render(simple) != render(simple._replace(closed=False))) < 1e-4
    # The culling is real: with every other face turned over, the shadows break up.
    mixed = mesh.faces.copy()
    mixed[::2] = mixed[::2, ::-1]
    assert np.mean(render(mesh._replace(faces=mixed)) == 0) < 0.9 * np.mean(two_sided == 0)


def test_batches_and_few_lights_agree(scene: Scene) -> None:
    mesh = _scene_mesh(scene, step=4)
    samples = _scene_samples(scene, factor=4)
    lights = candidate_lights(scene.normal, scene.offset, scene.centroid, count=300)
    with ShadowRenderer(mesh, scene.normal, scene.offset, samples) as renderer:
        all_at_once = renderer.render(lights)
        assert renderer.batch > len(lights)
        assert np.array_equal(renderer.render(lights[100:103]), all_at_once[100:103])
    with ShadowRenderer(mesh, scene.normal, scene.offset, samples, max_atlas_side=250) as small:
        assert small.batch == 12
        # Same pixels, but other atlas offsets: only sub-pixel snapping may differ.
        assert np.mean(small.render(lights) != all_at_once) < 1e-5
        assert small.error == "GL_NO_ERROR"


def test_lights_below_the_plane_and_empty_mesh() -> None:
    _, samples = _top_down(4)
    empty = Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32))
    with ShadowRenderer(empty, NORMAL, OFFSET, samples) as renderer:
        assert renderer.render([[0.0, 0.0, 0.5]]).tolist() == [[1] * 16]
        with pytest.raises(ValueError, match="above the plane"):
            renderer.render([[0.0, 0.0, 1.5]])


def test_simplified_mesh_keeps_the_shadows(scene: Scene) -> None:
    mesh = _scene_mesh(scene)
    simple = simplify_mesh(mesh, max_faces=len(mesh.faces) // 4)
    assert len(simple.faces) <= len(mesh.faces) // 4
    assert simplify_mesh(simple, max_faces=len(simple.faces)) is simple
    heights = simple.vertices.astype(np.float64) @ scene.normal + scene.offset
    edges = np.sort(simple.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.abs(heights[unique[counts == 1]]).max() < 1e-5
    samples = _scene_samples(scene)
    lights = candidate_lights(scene.normal, scene.offset, scene.centroid, count=128)
    full = _render(mesh, scene, samples, lights)
    assert np.mean(_render(simple, scene, samples, lights) == full) >= 0.995
