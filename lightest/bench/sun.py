"""Outdoor mode: per-frame shadow labels + sun direction at 640x480, and its accuracy."""

from __future__ import annotations

import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np

from lightest.bench.table import BenchRow
from lightest.recordings import open_recording
from lightest.sun import SunEstimator, SunPath, stack_pass
from lightest.synth import load_truth
from lightest.synth.outdoor import OutdoorConfig, generate_outdoor, load_outdoor, write_outdoor


def _angle(a: np.ndarray | None, b: list[float]) -> float:
    return 180.0 if a is None else float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def run(*, frames: int = 19, seed: int = 1) -> list[BenchRow]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_outdoor(out, generate_outdoor(OutdoorConfig(frames=frames), seed), progress=False)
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
    estimator = SunEstimator(stack.points, stack.luminances, path=path)
    x, y = stack.points.pixels.T
    ms, ransac, sun_path, minutes, accuracy = [], [], [], [], []
    for i, luminance in enumerate(stack.luminances):
        start = time.perf_counter()
        result = estimator.estimate(luminance)
        ms.append(1000 * (time.perf_counter() - start))
        want = meta["frames"][i]
        ransac.append(_angle(result.ransac.direction, want["sun_direction"]))
        sun_path.append(_angle(result.best.direction, want["sun_direction"]))
        if result.time is not None:
            minutes.append(abs(result.time - want["unix_time"]) / 60)
        known = result.labels != 0
        lit = truth.visibility(i, 0)[y, x]
        accuracy.append(100 * np.mean((result.labels[known] == 1) == lit[known]))
    return [
        BenchRow(
            "sun", "labels + direction 640x480", float(np.median(ms)), "ms/frame", 50.0, False
        ),
        BenchRow("sun", "ransac median error", float(np.median(ransac)), "deg", 10.0, False),
        BenchRow("sun", "sun path median error", float(np.median(sun_path)), "deg", 5.0, False),
        BenchRow(
            "sun",
            "time of day median error",
            float(np.median(minutes or [1e9])),
            "min",
            20.0,
            False,
        ),
        BenchRow("sun", "label accuracy (labeled)", float(np.mean(accuracy)), "%", 95.0),
    ]
