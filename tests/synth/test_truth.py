"""Writing a synthetic recording and reading its truth back (write_synth, load_truth and the
folder reader end to end), and truth files that are broken or older."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lightest.recordings import RecordingError, open_recording
from lightest.synth import SceneConfig, generate_scene, load_truth, write_synth
from lightest.synth.render import render


def test_truth_round_trip_through_a_folder_recording(tmp_path, tiny: SceneConfig) -> None:
    scene = generate_scene(tiny, 4)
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


def test_a_broken_truth_names_its_file(tmp_path, tiny: SceneConfig) -> None:
    write_synth(tmp_path, generate_scene(tiny, 1), fmt="folder", progress=False)
    truth_file = tmp_path / "truth.json"
    data = json.loads(truth_file.read_text())
    del data["plane"]
    truth_file.write_text(json.dumps(data))
    with pytest.raises(RecordingError, match=r"truth\.json"):
        load_truth(tmp_path)
    (tmp_path / "masks.npz").write_bytes(b"not a zip")
    with pytest.raises(RecordingError, match=r"masks\.npz"):
        load_truth(tmp_path)


def test_truth_records_the_radii_and_old_truth_reads_as_point_lights(
    tmp_path, tiny: SceneConfig
) -> None:
    config = tiny.replace(light_radius_m=(0.01, 0.03))
    scene = generate_scene(config, 2)
    write_synth(tmp_path / "soft", scene, fmt="folder", progress=False)
    truth = load_truth(tmp_path / "soft")
    radii = [light.radius for light in truth.lights]
    assert radii == [light.radius for light in scene.lights]
    assert all(0.01 <= r <= 0.03 for r in radii) and radii[0] != radii[1]
    assert truth.config["light_radius_m"] == [0.01, 0.03]
    write_synth(tmp_path / "hard", generate_scene(tiny, 2), fmt="folder")
    data = json.loads((tmp_path / "hard" / "truth.json").read_text())
    assert "light_radius_m" not in data["config"]
    assert all("radius" not in light for light in data["lights"])
    assert [light.radius for light in load_truth(tmp_path / "hard").lights] == [0.0, 0.0]
