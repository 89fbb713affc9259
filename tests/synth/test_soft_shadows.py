"""Area lights: penumbrae against similar triangles, and lamps changing nothing but shadows."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lightest.synth import PRESETS, Occluder, Renderer, SceneConfig, generate_scene, load_truth
from lightest.synth.render import LAMP_SAMPLES, lamp_points, visible_fraction
from lightest.synth.shapes import segment_blocked
from lightest.synth.writer import write_synth

SMALL = SceneConfig(
    scale=0.5, reference_frames=2, static_frames=2, move_frames=4, switch_frames=3, dim_frames=3
)

#: A box standing on the plane z = 0 under a lamp straight above its centre.
HALF_WIDTH, HEIGHT, LAMP_HEIGHT, LAMP_RADIUS = 0.05, 0.2, 1.2, 0.03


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


def test_truth_records_the_radii_and_old_truth_reads_as_point_lights(tmp_path) -> None:
    config = SMALL.replace(scale=0.25, light_radius_m=(0.01, 0.03))
    scene = generate_scene(config, 2)
    write_synth(tmp_path / "soft", scene, fmt="folder", progress=False)
    truth = load_truth(tmp_path / "soft")
    radii = [light.radius for light in truth.lights]
    assert radii == [light.radius for light in scene.lights]
    assert all(0.01 <= r <= 0.03 for r in radii) and radii[0] != radii[1]
    assert truth.config["light_radius_m"] == [0.01, 0.03]
    write_synth(tmp_path / "hard", generate_scene(SMALL.replace(scale=0.25), 2), fmt="folder")
    data = json.loads((tmp_path / "hard" / "truth.json").read_text())
    assert "light_radius_m" not in data["config"]
    assert all("radius" not in light for light in data["lights"])
    assert [light.radius for light in load_truth(tmp_path / "hard").lights] == [0.0, 0.0]


def test_soft_preset_and_bad_radii() -> None:
    assert PRESETS["soft"] == PRESETS["default"].replace(light_radius_m=(0.0, 0.03))
    assert not PRESETS["default"].area_lights and PRESETS["soft"].area_lights
    for radii in [(-0.01, 0.02), (0.03, 0.01)]:
        with pytest.raises(ValueError, match="light_radius_m"):
            SceneConfig(light_radius_m=radii)
