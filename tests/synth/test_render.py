"""The rendered physics against analytic values computed here, independently of the renderer;
area lights' penumbrae against similar triangles, and lamps changing nothing but shadows."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from lightest.camera import pixel_rays
from lightest.recordings import DepthRegistration
from lightest.synth import Occluder, Renderer, SceneConfig, generate_scene
from lightest.synth.render import LAMP_SAMPLES, lamp_points, visible_fraction
from lightest.synth.shapes import segment_blocked

#: Small cameras keep every test well under a second of rendering.
SMALL = SceneConfig(
    scale=0.5, reference_frames=2, static_frames=2, move_frames=4, switch_frames=3, dim_frames=3
)

#: A box standing on the plane z = 0 under a lamp straight above its centre.
HALF_WIDTH, HEIGHT, LAMP_HEIGHT, LAMP_RADIUS = 0.05, 0.2, 1.2, 0.03


def _static(renderer: Renderer):
    state = next(s for s in renderer.scene.frames if s.segment == "static")
    return renderer.frame(state)


def _project(points: np.ndarray, intrinsics) -> np.ndarray:
    return np.stack(
        [
            intrinsics.fx * points[:, 0] / points[:, 2] + intrinsics.cx,
            intrinsics.fy * points[:, 1] / points[:, 2] + intrinsics.cy,
        ],
        axis=1,
    )


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_box_shadow_is_the_projection_of_the_box_onto_the_plane(seed: int) -> None:
    config = SMALL.replace(lights=1, occluders=1, occluder_kinds=("box",))
    scene = generate_scene(config, seed)
    renderer = Renderer(scene)
    frame = _static(renderer)
    box, plane = scene.occluders[0], scene.plane
    light = np.asarray(frame.state.lights[0].position)
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    corners = box.position + (signs * box.size / 2) @ box.rotation.T
    # Each corner, seen from the light, lands where the ray light -> corner meets the plane.
    rays = corners - light
    s = -(plane.normal @ light + plane.offset) / (rays @ plane.normal)
    on_plane = light + s[:, None] * rays
    np.testing.assert_allclose(on_plane @ plane.normal + plane.offset, 0, atol=1e-9)
    pixels = _project(on_plane, scene.color)
    hull = cv2.convexHull(pixels.astype(np.float32))[:, 0].astype(np.float64)
    h, w = frame.shadow.shape
    v, u = np.mgrid[0:h, 0:w]
    centres = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
    # A pixel centre is inside the convex hull when it is left of no edge (hull is ordered).
    edges = np.roll(hull, -1, axis=0) - hull
    cross = edges[:, 0] * (centres[:, None, 1] - hull[:, 1]) - edges[:, 1] * (
        centres[:, None, 0] - hull[:, 0]
    )
    inside = (np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)).reshape(h, w)
    plane_mask = renderer.plane_mask
    expected = inside & plane_mask
    assert expected.sum() > 100, "the shadow should be visible"
    # Exact up to a pixel centre lying on the outline within rounding.
    assert (expected ^ frame.shadow).sum() <= 1
    # The only shadowed pixels are plane pixels.
    assert not (frame.shadow & ~plane_mask).any()


def test_irradiance_is_ambient_plus_cosine_over_r2_normalized_at_the_centre() -> None:
    scene = generate_scene(SMALL.replace(lights=3, occluders=0), 11)
    renderer = Renderer(scene)
    frame = _static(renderer)
    state = frame.state
    total = state.ambient + sum(light.intensity for light in state.lights)
    assert total == pytest.approx(1.0, abs=1e-12)
    # Analytic irradiance at every plane pixel: no occluders, so no shadows.
    plane = scene.plane
    rays = pixel_rays(scene.color).reshape(-1, 3).astype(np.float64)
    points = rays * (-plane.offset / (rays @ plane.normal))[:, None]
    expected = np.broadcast_to(state.ambient * np.asarray(state.ambient_color), points.shape)
    expected = expected.copy()
    for light in state.lights:
        position = np.asarray(light.position)

        def falloff(p: np.ndarray, position: np.ndarray = position) -> np.ndarray:
            w = position - p
            r = np.linalg.norm(w, axis=-1)
            return (w @ plane.normal) / r**3

        g = falloff(points) / falloff(plane.centre[None])[0]
        expected += np.outer(light.intensity * g, light.color)
    on_plane = renderer.plane_mask.ravel()
    got = frame.irradiance.reshape(-1, 3)[on_plane]
    np.testing.assert_allclose(got, expected[on_plane], rtol=1e-5)
    # At the pixel nearest the plane centre, E is La*c_a + sum L_i c_i within 1%.
    u, v = _project(plane.centre[None], scene.color)[0]
    centre = frame.irradiance[round(v), round(u)]
    nominal = state.ambient * np.asarray(state.ambient_color) + sum(
        light.intensity * np.asarray(light.color) for light in state.lights
    )
    np.testing.assert_allclose(centre, nominal, rtol=0.01)


def test_reference_frames_are_shadowless_with_unit_irradiance() -> None:
    scene = generate_scene(SMALL.replace(lights=2, occluders=4), 5)
    renderer = Renderer(scene)
    start, stop = scene.reference_frames
    assert (start, stop) == (0, 2)
    surface = renderer.labels >= 0
    for state in scene.frames[start:stop]:
        frame = renderer.frame(state)
        assert frame.segment == "reference"
        assert not frame.shadow.any()
        assert not any(light.on for light in state.lights)
        np.testing.assert_array_equal(frame.irradiance[surface], 1.0)
    static = _static(renderer)
    assert static.shadow.any(), "lit frames do cast shadows"


def test_sphere_self_shadow_is_its_terminator() -> None:
    scene = generate_scene(SMALL.replace(lights=1, occluders=1, occluder_kinds=("sphere",)), 8)
    renderer = Renderer(scene)
    frame = _static(renderer)
    sphere = scene.occluders[0]
    light = np.asarray(frame.state.lights[0].position)
    on_sphere = (renderer.labels == 1).ravel()
    rays = pixel_rays(scene.color).reshape(-1, 3).astype(np.float64)[on_sphere]
    # Camera ray / sphere: |t r - c|^2 = R^2, nearest root.
    a = np.einsum("ij,ij->i", rays, rays)
    b = rays @ sphere.position
    c = sphere.position @ sphere.position - sphere.radius**2
    t = (b - np.sqrt(b * b - a * c)) / a
    points = rays * t[:, None]
    normals = (points - sphere.position) / sphere.radius
    expected = np.einsum("ij,ij->i", normals, light - points) > 0
    got = frame.visibility[0].ravel()[on_sphere]
    assert 0.2 < expected.mean() < 1.0
    assert (got == expected).mean() > 0.999


def _depth_frame_rays(scene) -> tuple[np.ndarray, np.ndarray]:
    """Origin (3,) and ray directions (N, 3) of the depth camera, in the color frame."""
    pose = scene.depth_to_color
    rays = pixel_rays(scene.depth).reshape(-1, 3).astype(np.float64)
    return pose.translation, rays @ pose.rotation.T


def _clear_of_occluders(scene, origin: np.ndarray, dirs: np.ndarray, margin: float) -> np.ndarray:
    """Rays passing farther than their bounding ball (+ margin) from every occluder."""
    clear = np.ones(len(dirs), dtype=bool)
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    for occluder in scene.occluders:
        to_centre = occluder.position - origin
        along = unit @ to_centre
        miss = np.linalg.norm(to_centre - along[:, None] * unit, axis=1)
        clear &= miss > np.linalg.norm(occluder.size) / 2 + margin
    return clear


def test_depth_of_plane_pixels_is_the_ray_plane_depth_within_noise() -> None:
    config = SMALL.replace(occluders=3)
    scene = generate_scene(config, 21)
    frame = _static(Renderer(scene))
    plane = scene.plane
    origin, dirs = _depth_frame_rays(scene)
    # Rays have unit z in the depth camera: the ray parameter of the plane hit is the depth.
    z = -(plane.normal @ origin + plane.offset) / (dirs @ plane.normal)
    uv = plane.coords(origin + z[:, None] * dirs)
    inside = (np.abs(uv[:, 0]) < plane.size[0] / 2 - 0.02) & (
        np.abs(uv[:, 1]) < plane.size[1] / 2 - 0.02
    )
    usable = inside & _clear_of_occluders(scene, origin, dirs, 0.02) & (z > 0)
    raw = frame.depth.ravel()
    valid = usable & (raw > 0)
    assert valid.sum() > 0.85 * usable.sum(), "holes should stay a small share"
    sigma = config.depth_noise * z[valid] ** 2
    err = raw[valid] * scene.depth_units - z[valid]
    assert np.mean(np.abs(err) <= 3 * sigma + 0.0005) > 0.995
    normalized = err / sigma
    assert abs(normalized.mean()) < 0.05
    assert 0.9 < normalized.std() < 1.15


def test_registered_depth_lands_on_the_color_plane_mask() -> None:
    scene = generate_scene(SMALL.replace(occluders=3), 22)
    renderer = Renderer(scene)
    frame = _static(renderer)
    registration = DepthRegistration(
        scene.depth, scene.color, scene.depth_to_color, depth_units=scene.depth_units
    )
    registered = registration(frame.depth)
    plane = scene.plane
    rays = pixel_rays(scene.color).astype(np.float64)
    z_plane = -plane.offset / (rays @ plane.normal)
    sigma = scene.config.depth_noise * z_plane**2
    with np.errstate(invalid="ignore"):
        matches = np.abs(registered - z_plane) <= 3 * sigma + 0.002
    kernel = np.ones((5, 5), np.uint8)
    plane_mask = renderer.plane_mask.astype(np.uint8)
    inner = cv2.erode(plane_mask, kernel).astype(bool)
    outer = cv2.dilate(plane_mask, kernel).astype(bool)
    assert matches[inner].mean() > 0.85
    off_plane = np.isfinite(registered) & ~outer
    assert off_plane.sum() > 100, "occluders get depth too"
    assert matches[off_plane].mean() < 0.05


def test_same_seed_same_recording() -> None:
    config = SMALL.replace(scale=0.25)
    first = [f for f in Renderer(generate_scene(config, 9)).frames()]
    second = [f for f in Renderer(generate_scene(config, 9)).frames()]
    other = next(Renderer(generate_scene(config, 10)).frames())
    for a, b in zip(first, second, strict=True):
        assert a.state == b.state
        np.testing.assert_array_equal(a.color, b.color)
        np.testing.assert_array_equal(a.depth, b.depth)
    assert not np.array_equal(first[0].color, other.color)


def _penumbra(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """x (m) along y = 0 on the plane beyond the box's x = +a face, and the share of the
    lamp each point sees."""
    box = Occluder(
        "box",
        [0.0, 0.0, HEIGHT / 2],
        np.eye(3),
        [2 * HALF_WIDTH, 2 * HALF_WIDTH, HEIGHT],
        [0.5, 0.5, 0.5],
    )
    x = np.arange(HALF_WIDTH + 0.001, HALF_WIDTH + 0.05, 0.0001)
    points = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    normals = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    # The disc faces the origin (the plane centre): it lies flat, parallel to the plane.
    lamp = lamp_points(np.array([0.0, 0.0, LAMP_HEIGHT]), radius, np.zeros(3))
    return x, visible_fraction([box], points, normals, lamp)


def test_penumbra_of_a_box_edge_follows_similar_triangles() -> None:
    x, seen = _penumbra(LAMP_RADIUS)
    # The line from the lamp's point at x = s over the top edge (a, h) meets the plane at
    # a + (a - s) h / (H - h): s = +r bounds the umbra, s = -r the penumbra.
    ratio = HEIGHT / (LAMP_HEIGHT - HEIGHT)
    umbra_end = HALF_WIDTH + (HALF_WIDTH - LAMP_RADIUS) * ratio
    penumbra_end = HALF_WIDTH + (HALF_WIDTH + LAMP_RADIUS) * ratio
    width = 2 * LAMP_RADIUS * ratio
    # The samples stand r sqrt(pi / S) apart on the disc; on the plane, that times h / (H - h).
    spacing = LAMP_RADIUS * math.sqrt(math.pi / LAMP_SAMPLES) * ratio
    first_lit = x[np.argmax(seen > 0)]
    first_full = x[np.argmax(seen == 1)]
    assert abs(first_lit - umbra_end) <= spacing
    assert abs(first_full - penumbra_end) <= spacing
    assert abs((first_full - first_lit) - width) <= spacing
    assert width > 5 * spacing, "the check must resolve the penumbra"
    # Monotone across it, dark under and beside the box, fully lit beyond.
    assert np.all(np.diff(seen) >= 0)
    assert np.all(seen[x < umbra_end - spacing] == 0)
    assert np.all(seen[x > penumbra_end + spacing] == 1)
    # Half the lamp is seen on the point light's shadow edge, up to a sample or two.
    hard_edge = HALF_WIDTH * (1 + ratio)
    assert np.interp(hard_edge, x, seen) == pytest.approx(0.5, abs=2 / LAMP_SAMPLES)


def test_a_lamp_of_radius_zero_is_the_point_light() -> None:
    x, seen = _penumbra(0.0)
    assert set(np.unique(seen)) == {0.0, 1.0}
    hard_edge = HALF_WIDTH * (1 + HEIGHT / (LAMP_HEIGHT - HEIGHT))
    np.testing.assert_array_equal(seen == 1, x > hard_edge)


def test_radius_zero_renders_the_binary_visibility_of_a_point_light() -> None:
    scene = generate_scene(SMALL.replace(occluders=4), 3)
    renderer = Renderer(scene)
    light = scene.lights[0]
    assert light.radius == 0.0
    term = renderer.light_term(tuple(light.position))
    # A point sees a point light where it faces it and no occluder is in between.
    points, normals = renderer._points, renderer._normals
    facing = np.einsum("ij,ij->i", normals, light.position - points) > 0
    expected = facing & ~segment_blocked(scene.occluders, points, light.position)
    np.testing.assert_array_equal(term.visibility, expected.astype(np.float64))
    assert 0.02 < 1 - expected.mean() < 0.9


def _soft_and_hard(seed: int, lights: int = 2):
    config = SMALL.replace(lights=lights)
    soft = generate_scene(config.replace(light_radius_m=(0.03, 0.03)), seed)
    hard = generate_scene(config, seed)
    state = next(s for s in soft.frames if s.segment == "static")
    return Renderer(soft).frame(state), Renderer(hard).frame(state), soft, hard


def test_lamps_change_the_shadows_and_nothing_else() -> None:
    soft_frame, hard_frame, soft, hard = _soft_and_hard(6)
    assert [light.radius for light in soft.lights] == [0.03, 0.03]
    assert soft.frames == hard.frames and soft.noise_seed == hard.noise_seed
    for a, b in zip(soft.lights, hard.lights, strict=True):
        assert a.to_dict() == {**b.to_dict(), "radius": 0.03}
    fraction = soft_frame.visible_fraction
    penumbra = (fraction > 0) & (fraction < 1)
    assert penumbra.sum() > 50, "3 cm lamps cast visible penumbrae"
    assert set(np.unique(hard_frame.visible_fraction)) == {0.0, 1.0}
    np.testing.assert_array_equal(soft_frame.visibility, fraction >= 0.5)
    # A pixel that sees all of every lamp gets exactly the point lights' irradiance.
    full = np.all(fraction == 1, axis=0)
    assert full.mean() > 0.3
    np.testing.assert_array_equal(soft_frame.irradiance[full], hard_frame.irradiance[full])
    # Penumbra pixels the point lights lit get less; ones they left dark get some.
    partial = np.any(penumbra & (hard_frame.visible_fraction == 1), axis=0) & ~np.any(
        (fraction < 1) & (hard_frame.visible_fraction == 0), axis=0
    )
    assert partial.any()
    assert np.all(soft_frame.irradiance[partial] < hard_frame.irradiance[partial])
    # The shadow masks (under half the lamp seen) differ from the hard ones at edges only.
    changed = soft_frame.shadow ^ hard_frame.shadow
    assert changed.sum() < 0.2 * hard_frame.shadow.sum()


def test_a_penumbra_pixel_gets_the_seen_share_of_the_lamp() -> None:
    soft_frame, hard_frame, *_ = _soft_and_hard(7, lights=1)
    state = soft_frame.state
    ambient = state.ambient * np.asarray(state.ambient_color)
    lit = hard_frame.visible_fraction[0] == 1
    fraction = soft_frame.visible_fraction[0][lit]
    assert ((fraction > 0) & (fraction < 1)).sum() > 20
    hard = hard_frame.irradiance[lit].astype(np.float64)
    direct = (soft_frame.irradiance[lit] - ambient) / (hard - ambient)
    # Irradiance is float32: each E is off by eps32 E, magnified by E / (E - ambient).
    tolerance = 4 * np.finfo(np.float32).eps * hard / (hard - ambient)
    assert np.all(np.abs(direct - fraction[:, None]) <= tolerance)
