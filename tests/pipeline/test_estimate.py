"""End to end: synthetic recordings through ``lightest estimate``, scored against their truth."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from lightest.cli import main
from lightest.evaluate import evaluate, frame_estimate, match_frame
from lightest.pipeline import EstimatorConfig, LightEstimator, prepare_scene
from lightest.recordings import open_recording
from lightest.solve import JointConfig
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

#: The committed recording: two tinted lights (shares 0.45 and 0.26), ambient 0.29.
DEFAULT = Path(__file__).resolve().parents[2] / "recordings" / "default"
#: Bounds the default estimator meets on it (precision, recall, intensity and ambient MAE
#: measured 1.00, 1.00, 0.012, 0.014). The strong light is found in every frame, 2-6 cm off
#: when still and up to 24 cm while it moves (median 0.062 m). The weak one (share 0.26, 79
#: degrees up, 3 m away) comes out 0.31-0.35 m too far in every frame: its distance, which
#: the falloff of the shading fixes, follows the 0.2 % smooth errors the recording's JPEG
#: color leaves in the first frame's fit, and the fits after it hold it there (what they
#: observed of it, kept while the other light moves). Which way it goes turns on the last
#: bits of the fit's sums (OpenBLAS's kernels): up to 0.49 m too far was measured. Until the
#: priors of lights still chosen were kept across a change of the set, it was lost for four
#: frames of the other light's move and fitted anew after (median 0.17 m; precision and
#: recall 0.92). So each light has its bound.
#: The shares are fitted to the measured shading with a free scale, then made shares of
#: intensity x color (as luminance shares, the tinted lights' were 0.045 and 0.034 off).
STRONG_BOUND_M = 0.1
WEAK_BOUND_M = 0.45
#: Farthest the strong light is in a static frame.
STATIC_BOUND_M = 0.18
PRECISION_BOUND = 0.9
RECALL_BOUND = 0.9
INTENSITY_BOUND = 0.03
AMBIENT_BOUND = 0.03
#: Half-size recordings of three reference and three static frames, nothing changing.
STATIC = {
    "scale": 0.5,
    "reference_frames": 3,
    "static_frames": 3,
    "move_frames": 0,
    "switch_frames": 0,
    "dim_frames": 0,
}
#: One white light over one box, for the no-occluder case.
EASY = PRESETS["easy"].replace(occluders=0, **STATIC)
#: One white light over one occluder, for the distance fit.
SINGLE = PRESETS["default"].replace(
    lights=1, occluders=1, tint=False, exposure_jitter=0.0, **STATIC
)


@pytest.fixture(scope="module")
def estimated(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """The JSON lines ``lightest estimate`` writes for the committed recording."""
    root = tmp_path_factory.mktemp("estimate")
    out = root / "lights.jsonl"
    recording = DEFAULT / "recording.db3"
    code = main(
        ["estimate", str(recording), "--out", str(out), "--cache", str(root / "cache"), "--quiet"]
    )
    assert code == 0
    return [json.loads(text) for text in out.read_text(encoding="utf-8").splitlines()]


def test_lines_follow_the_contract(estimated) -> None:
    lines = estimated
    truth = load_truth(DEFAULT)
    stop = truth.reference_frames[1]
    assert [line["frame"] for line in lines] == list(range(stop, len(truth.frames)))
    for line in lines:
        assert {"frame", "timestamp", "lights", "ambient", "timing_ms", "held"} <= line.keys()
        assert line["timestamp"] == pytest.approx(truth.frames[line["frame"]].timestamp, abs=1e-3)
        assert line["timing_ms"]["total"] > 0
        assert 0.0 <= line["ambient"] <= 1.0
        for light in line["lights"]:
            assert {"id", "position", "intensity", "color", "cct_k", "correlation"} <= light.keys()
            assert len(light["position"]) == 3
            assert len(light["color"]) == 3
            assert 0.0 <= light["intensity"] <= 1.0
        shares = line["ambient"] + sum(light["intensity"] for light in line["lights"])
        assert shares == pytest.approx(1.0, abs=1e-6)


def test_estimates_meet_measured_bounds(estimated) -> None:
    truth = load_truth(DEFAULT)
    result = evaluate(estimated, truth)
    by_light: dict[int, list[float]] = {}
    for line in estimated:
        state = truth.frames[line["frame"]]
        for t, e in match_frame(state, frame_estimate(line)).pairs:
            offset = np.subtract(line["lights"][e]["position"], state.lights[t].position)
            by_light.setdefault(t, []).append(float(np.linalg.norm(offset)))
    static = next(s for s in truth.segments if s.name == "static")
    shares = [light.intensity for light in truth.frames[static.start].lights]
    strong, weak = np.argsort(shares)[::-1]
    assert np.median(by_light[strong]) <= STRONG_BOUND_M
    assert np.median(by_light[weak]) <= WEAK_BOUND_M
    assert result.precision >= PRECISION_BOUND
    assert result.recall >= RECALL_BOUND
    assert result.intensity_mae <= INTENSITY_BOUND
    assert result.ambient_mae <= AMBIENT_BOUND
    assert result.max_jitter_m <= 0.01
    # The strong light is found in every static frame.
    by_frame = {line["frame"]: line for line in estimated}
    for index in range(static.start, static.stop):
        position = truth.frames[index].lights[strong].position
        errors = [
            np.linalg.norm(np.subtract(light["position"], position))
            for light in by_frame[index]["lights"]
        ]
        assert min(errors) <= STATIC_BOUND_M


def test_plane_without_occluders_has_no_lights(tmp_path: Path) -> None:
    recording = write_synth(tmp_path, generate_scene(EASY, 1), fmt="folder", progress=False)
    with open_recording(recording) as source:
        scene = prepare_scene(source)
        stop = scene.reference_frames[1]
        with LightEstimator(
            scene, source.color_intrinsics, config=EstimatorConfig(cache_dir=tmp_path / "cache")
        ) as estimator:
            estimates = [estimator.estimate(f) for f in source.frames(stop)]
    assert len(estimates) == EASY.static_frames
    for estimate in estimates:
        assert estimate.lights == ()
        assert estimate.ambient == pytest.approx(1.0)


def test_pooled_solver_finds_the_lights(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    truth = load_truth(DEFAULT)
    stop = truth.reference_frames[1]
    out = tmp_path / "lights.jsonl"
    recording = str(DEFAULT / "recording.db3")
    common = [recording, "--out", str(out), "--cache", str(tmp_path / "cache"), "--quiet"]
    assert main(["estimate", *common, "--pool", "0"]) == 2
    assert "--pool" in capsys.readouterr().err
    assert main(["estimate", *common, "--pool", "2", "--frames", f"{stop}:{stop + 6}"]) == 0
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert [line["frame"] for line in lines] == list(range(stop, stop + 6))
    result = evaluate(lines, truth)
    assert result.recall >= RECALL_BOUND and result.precision >= PRECISION_BOUND


@pytest.mark.parametrize("seed", [1, 2])
def test_the_falloff_fit_fixes_the_distance_shadows_leave(tmp_path: Path, seed: int) -> None:
    # A shadow pins its light's direction but hardly its distance: the grid and the
    # shadow-edge refinement leave these lights 0.84 and 1.42 m off, the fit of the
    # positions to the measured shading's falloff 5.0 and 1.3 cm (seed 1's light is 2.85 m
    # out, where the falloff fixes the distance least: 4.4 cm with twice the shadow search).
    recording = write_synth(tmp_path, generate_scene(SINGLE, seed), fmt="folder", progress=False)
    truth = load_truth(tmp_path)
    errors = []
    for enabled in (False, True):
        config = EstimatorConfig(cache_dir=tmp_path / "cache")
        solver = dataclasses.replace(config.solver, joint=JointConfig(enabled=enabled))
        with open_recording(recording) as source:
            scene = prepare_scene(source)
            stop = scene.reference_frames[1]
            with LightEstimator(
                scene, source.color_intrinsics, config=dataclasses.replace(config, solver=solver)
            ) as estimator:
                estimates = [estimator.estimate(f) for f in source.frames(stop)]
        assert all(len(e.lights) == 1 for e in estimates)
        true_position = truth.frames[stop].lights[0].position
        errors.append(
            np.median([np.linalg.norm(e.lights[0].position - true_position) for e in estimates])
        )
    shadows_only, fitted = errors
    assert fitted <= 0.06
    assert shadows_only > 0.3


def test_estimate_with_a_lag_repeats_exactly_and_finds_the_light(tmp_path: Path) -> None:
    # The solver in its own process, its lights used two frames later: as serve does, on a
    # fixed schedule, so two runs write the same lines.
    config = SINGLE.replace(static_frames=6)
    recording = write_synth(tmp_path, generate_scene(config, 3), fmt="folder", progress=False)
    runs = []
    for run in range(2):
        out = tmp_path / f"lights{run}.jsonl"
        common = ["--out", str(out), "--cache", str(tmp_path / "cache"), "--quiet"]
        assert main(["estimate", str(recording), *common, "--lag", "2"]) == 0
        lines = [json.loads(line) for line in out.read_text().splitlines()]
        for line in lines:
            del line["timing_ms"]
        runs.append(lines)
    assert runs[0] == runs[1]
    result = evaluate(runs[0], load_truth(tmp_path))
    assert result.precision == result.recall == 1.0
    assert result.median_position_error_m < 0.05
