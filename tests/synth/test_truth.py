"""Writing a synthetic recording and reading its truth back; the timeline it describes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lightest.cli import main
from lightest.recordings import WRITE_FORMATS, RecordingError, open_recording
from lightest.synth import SceneConfig, generate_scene, load_truth, write_synth
from lightest.synth.render import render

TINY = SceneConfig(
    scale=0.25, reference_frames=2, static_frames=2, move_frames=4, switch_frames=3, dim_frames=3
)


def test_truth_round_trip_through_a_folder_recording(tmp_path) -> None:
    scene = generate_scene(TINY, 4)
    path = write_synth(tmp_path, scene, fmt="folder", progress=False)
    truth = load_truth(tmp_path)
    assert path == tmp_path / "recording_tum" and truth.recording == path.name
    assert (truth.color, truth.depth) == (scene.color, scene.depth)
    assert truth.depth_to_color == scene.depth_to_color
    assert truth.plane.to_dict() == scene.plane.to_dict()
    assert [light.to_dict() for light in truth.lights] == [
        light.to_dict() for light in scene.lights
    ]
    assert [o.to_dict() for o in truth.occluders] == [o.to_dict() for o in scene.occluders]
    assert truth.frames == scene.frames
    assert truth.segments == scene.segments
    assert truth.reference_frames == (0, 2)
    assert truth.seed == 4 and truth.fps == 30.0
    frames = list(render(scene))
    plane_mask = frames[0].irradiance.any(axis=-1) & ~truth.occluder_mask
    np.testing.assert_array_equal(truth.plane_mask, plane_mask)
    np.testing.assert_array_equal(truth.shadow, np.array([f.shadow for f in frames]))
    for frame in frames:
        for light in range(len(scene.lights)):
            np.testing.assert_array_equal(
                truth.visibility(frame.index, light), frame.visibility[light]
            )
    # Distinct positions only: the moving light's four, the others' one each.
    assert len(truth.visibility_masks) == 4 + len(scene.lights)
    with open_recording(path) as recording:
        assert len(recording) == len(frames)
        for got, want in zip(recording.frames(), frames, strict=True):
            np.testing.assert_array_equal(got.color, want.color)
            assert got.timestamp == pytest.approx(want.timestamp, abs=1e-6)


def test_a_broken_truth_names_its_file(tmp_path) -> None:
    write_synth(tmp_path, generate_scene(TINY, 1), fmt="folder", progress=False)
    truth_file = tmp_path / "truth.json"
    data = json.loads(truth_file.read_text())
    del data["plane"]
    truth_file.write_text(json.dumps(data))
    with pytest.raises(RecordingError, match=r"truth\.json"):
        load_truth(tmp_path)
    (tmp_path / "masks.npz").write_bytes(b"not a zip")
    with pytest.raises(RecordingError, match=r"masks\.npz"):
        load_truth(tmp_path)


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


def test_fixed_exposure_and_white_lights() -> None:
    scene = generate_scene(TINY.replace(exposure_jitter=0.0, tint=False), 3)
    assert {f.exposure for f in scene.frames} == {TINY.exposure}
    assert all(light.color == (1.0, 1.0, 1.0) and light.cct_k is None for light in scene.lights)


def test_cli_writes_a_recording_and_rejects_bad_options(tmp_path, capsys) -> None:
    out = tmp_path / "synth"
    args = ["synth", "--out", str(out), "--format", "folder", "--scale", "0.25", "--quiet"]
    segments = [
        "--reference-frames",
        "1",
        "--static-frames",
        "1",
        "--move-frames",
        "2",
        "--switch-frames",
        "0",
        "--dim-frames",
        "0",
    ]
    assert main([*args, *segments, "--lights", "1", "--white", "--seed", "5"]) == 0
    truth = load_truth(out)
    assert len(truth.frames) == 4 and len(truth.lights) == 1 and truth.seed == 5
    assert truth.lights[0].cct_k is None
    assert "recording_tum" in capsys.readouterr().out
    assert main([*args, "--lights", "0"]) == 2
    assert "lights" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", WRITE_FORMATS)
def test_every_format_reads_back_the_rendered_frames(tmp_path, fmt: str) -> None:
    scene = generate_scene(TINY.replace(move_frames=1, switch_frames=1, dim_frames=1), 6)
    path = write_synth(tmp_path, scene, fmt=fmt, progress=False)
    assert load_truth(tmp_path).recording == path.name
    frames = list(render(scene))
    with open_recording(path) as recording:
        assert len(recording) == len(frames)
        for got, want in zip(recording.frames(), frames, strict=True):
            np.testing.assert_array_equal(got.color, want.color)
