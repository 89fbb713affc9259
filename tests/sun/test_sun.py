from __future__ import annotations

import json
from datetime import date, datetime
from pathlib import Path

import numpy as np
import pytest

from lightest.recordings import open_recording
from lightest.sun import SunEstimator, SunPath, stack_pass
from lightest.synth import load_truth
from lightest.synth.outdoor import OutdoorConfig, generate_outdoor, load_outdoor, write_outdoor


@pytest.fixture(scope="module")
def outdoor(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("outdoor")
    write_outdoor(out, generate_outdoor(OutdoorConfig(scale=0.5, frames=13), 1), progress=False)
    return out


def _setup(out: Path) -> tuple:
    truth, meta = load_truth(out), load_outdoor(out)
    with open_recording(out / "recording.db3") as recording:
        stack = stack_pass(recording.frames(), recording.color_intrinsics)
    path = SunPath.from_vectors(
        meta["latitude"],
        meta["longitude"],
        date.fromisoformat(meta["date"]),
        np.array(meta["north"]),
        np.array(meta["up"]),
    )
    return truth, meta, stack, SunEstimator(stack.points, stack.luminances, path=path)


def test_truth_sun_is_on_the_sun_path(outdoor: Path) -> None:
    _, meta, _, estimator = _setup(outdoor)
    directions, times = estimator.path.candidates()
    for frame in meta["frames"]:
        nearest = np.argmin(np.abs(times - frame["unix_time"]))
        assert directions[nearest] @ frame["sun_direction"] > np.cos(np.radians(0.5))


def test_shadow_labels_match_truth_whatever_the_exposure(outdoor: Path) -> None:
    truth, _, stack, estimator = _setup(outdoor)
    x, y = stack.points.pixels.T
    accuracy, coverage = [], []
    for i, luminance in enumerate(stack.luminances):
        labels = estimator.labeler.labels(estimator.labeler.scores(luminance))
        # Ratio of ratios: a 3x exposure change leaves the labels unchanged.
        brighter = estimator.labeler.labels(estimator.labeler.scores(3.0 * luminance))
        assert np.array_equal(labels, brighter)
        lit = truth.visibility(i, 0)[y, x]
        known = labels != 0
        accuracy.append(np.mean((labels[known] == 1) == lit[known]))
        coverage.append(known.mean())
    assert np.mean(accuracy) >= 0.94  # measured 0.97
    assert np.mean(coverage) >= 0.5  # measured 0.65


@pytest.mark.parametrize("constrained", [False, True])
def test_cli_lines_follow_the_contract(outdoor: Path, tmp_path: Path, constrained: bool) -> None:
    from lightest.cli import main

    meta = load_outdoor(outdoor)
    out = tmp_path / "sun.jsonl"
    args = ["sun", str(outdoor / "recording.db3"), "--out", str(out)]
    if constrained:
        args += ["--lat", str(meta["latitude"]), "--lon", str(meta["longitude"])]
        args += ["--date", meta["date"], "--north=" + ",".join(map(str, meta["north"]))]
        args += ["--up=" + ",".join(map(str, meta["up"]))]
    assert main(args) == 0
    lines = [json.loads(text) for text in out.read_text(encoding="utf-8").splitlines()]
    assert [line["frame"] for line in lines] == list(range(len(meta["frames"])))
    found = [line for line in lines if line["sun_direction"] is not None]
    print(f"{len(found)} of {len(lines)} frames with a direction")
    assert len(found) >= len(lines) // 2
    for line in lines:
        assert {"frame", "timestamp", "sun_direction", "inliers", "method"} <= line.keys()
        assert isinstance(line["inliers"], int)
    for line in found:
        assert np.linalg.norm(line["sun_direction"]) == pytest.approx(1.0, abs=1e-6)
        assert line["method"] == ("sun_path" if constrained else "ransac")
        if constrained:
            datetime.fromisoformat(line["estimated_time_utc"])
    assert not list(tmp_path.glob(".sun.jsonl.*"))  # the temporary file was renamed
