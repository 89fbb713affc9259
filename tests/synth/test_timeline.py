"""The timeline of a synthetic scene: its segments, stamps, exposures and the lights' states."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightest.synth import SceneConfig, generate_scene


def test_timeline_segments() -> None:
    config = SceneConfig(lights=3, exposure_jitter=0.3)
    scene = generate_scene(config, 12)
    by_name = {segment.name: segment for segment in scene.segments}
    frames = scene.frames
    assert [s.name for s in scene.segments] == ["reference", "static", "move", "switch", "dim"]
    assert len(frames) == config.frame_count == 100
    # 30 fps color; depth a few ms late, never in step.
    np.testing.assert_allclose(np.diff([f.timestamp for f in frames]), 1 / 30)
    delays = np.array([f.depth_timestamp - f.timestamp for f in frames])
    assert (delays > 0.0015).all() and (delays < 0.0086).all()
    exposures = np.array([f.exposure for f in frames]) / config.exposure
    assert exposures.min() >= math.exp(-0.3) - 1e-12 and exposures.max() <= math.exp(0.3) + 1e-12
    assert np.ptp(exposures) > 0.1
    static = frames[by_name["static"].start]
    assert static.ambient + sum(light.intensity for light in static.lights) == pytest.approx(1)
    move = by_name["move"]
    path = np.array([frames[i].lights[move.light].position for i in range(move.start, move.stop)])
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.min() > 0 and steps.max() < 0.15, "the light moves smoothly"
    home = np.asarray(scene.lights[move.light].position)
    assert np.linalg.norm(path - home, axis=1).max() > 0.2
    switch = by_name["switch"]
    on = [frames[i].lights[switch.light].on for i in range(switch.start, switch.stop)]
    assert on[0] and on[-1] and not all(on)
    dim = by_name["dim"]
    levels = [frames[i].lights[dim.light].intensity for i in range(dim.start, dim.stop)]
    nominal = scene.lights[dim.light].intensity
    assert max(levels) <= nominal and min(levels) < 0.4 * nominal
    # Lights stay above the plane and apart from the camera.
    for light in scene.lights:
        assert scene.plane.normal @ light.position + scene.plane.offset > 0.5


@pytest.mark.parametrize("speed", [0.2, 1.0])
def test_a_light_moving_at_a_steady_speed(speed: float) -> None:
    config = SceneConfig(lights=2, move_speed_mps=speed)
    scene = generate_scene(config, 5)
    move = next(s for s in scene.segments if s.name == "move")
    path = np.array(
        [scene.frames[i].lights[move.light].position for i in range(move.start, move.stop)]
    )
    # Chords of a level circle of radius r, each the arc speed / fps long.
    centre = scene.plane.centre
    up = scene.plane.normal
    radial = path - centre
    r = np.linalg.norm(radial - np.outer(radial @ up, up), axis=1)
    chord = 2 * r[0] * np.sin(speed / config.fps / r[0] / 2)
    np.testing.assert_allclose(np.linalg.norm(np.diff(path, axis=0), axis=1), chord, rtol=1e-9)
    np.testing.assert_allclose(r, r[0], rtol=1e-9)
    # About the plane centre: the same distance and height throughout.
    np.testing.assert_allclose(
        np.linalg.norm(path - centre, axis=1), np.linalg.norm(path[0] - centre)
    )
    heights = path @ scene.plane.normal + scene.plane.offset
    np.testing.assert_allclose(heights, heights[0])
    np.testing.assert_allclose(path[0], scene.lights[move.light].position)
    with pytest.raises(ValueError, match="move_speed_mps"):
        SceneConfig(move_speed_mps=0.0)


def test_a_light_carried_along_a_line() -> None:
    config = SceneConfig(lights=2, move_speed_mps=0.8, move_path="line")
    distances = []
    for seed in range(6):
        scene = generate_scene(config, seed)
        move = next(s for s in scene.segments if s.name == "move")
        path = np.array(
            [scene.frames[i].lights[move.light].position for i in range(move.start, move.stop)]
        )
        # Level, straight and steady: equal steps, all the same way, parallel to the plane.
        steps = np.diff(path, axis=0)
        np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 0.8 / config.fps, rtol=1e-9)
        np.testing.assert_allclose(steps, np.broadcast_to(steps[0], steps.shape), atol=1e-12)
        np.testing.assert_allclose(steps @ scene.plane.normal, 0.0, atol=1e-12)
        np.testing.assert_allclose(path[0], scene.lights[move.light].position)
        centre = scene.plane.centre
        distances.append(np.linalg.norm(path[-1] - centre) - np.linalg.norm(path[0] - centre))
    # Headings any way round: some lamps carried nearer the scene, some away.
    assert min(distances) < -0.1 and max(distances) > 0.1, distances
    with pytest.raises(ValueError, match="move_path"):
        SceneConfig(move_path="spiral")
    with pytest.raises(ValueError, match="needs move_speed_mps"):
        SceneConfig(move_path="line")


def test_segments_follow_the_config_in_order_with_their_lengths() -> None:
    config = SceneConfig(
        lights=2, reference_frames=3, static_frames=0, move_frames=5, switch_frames=2, dim_frames=4
    )
    scene = generate_scene(config, 1)
    spans = [(s.name, s.start, s.stop, s.light) for s in scene.segments]
    # An empty segment keeps its place; move acts on light 0, switch and dim on the last one.
    assert spans == [
        ("reference", 0, 3, None),
        ("static", 3, 3, None),
        ("move", 3, 8, 0),
        ("switch", 8, 10, 1),
        ("dim", 10, 14, 1),
    ]
    assert [f.segment for f in scene.frames] == ["reference"] * 3 + ["move"] * 5 + [
        "switch"
    ] * 2 + ["dim"] * 4
    assert [f.index for f in scene.frames] == list(range(14))
    reference = scene.frames[0]
    assert reference.is_reference and reference.ambient == 1.0
    assert not any(light.on for light in reference.lights)
