"""Outdoor mode: per-frame shadow labels + sun direction at 640x480, and its accuracy."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from lightest.bench.table import BenchRow
from lightest.recordings import open_recording
from lightest.sun import SunEstimator, SunPath, stack_pass
from lightest.synth import OutdoorConfig, generate_outdoor, load_outdoor, load_truth, write_outdoor


def _angle(a: np.ndarray | None, b: list[float]) -> float:
    return 180.0 if a is None else float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


#: Outdoor recordings of the suite: different scenes, sun paths and exposure sequences.
SEEDS = (1, 2, 3)


def run(*, frames: int = 19, seeds: tuple[int, ...] = SEEDS) -> list[BenchRow]:
    """Per-frame cost and accuracy pooled over the frames of every recording, plus each
    recording's own medians (unscored) so a bad scene is not hidden by the pool."""
    pooled: dict[str, list[float]] = {}
    rows = []
    for seed in seeds:
        errors = _measure(frames, seed)
        for name, values in errors.items():
            pooled.setdefault(name, []).extend(values)
        rows += [
            BenchRow("sun", f"seed {seed}: ransac median error", _median(errors["ransac"]), "deg"),
            BenchRow(
                "sun", f"seed {seed}: sun path median error", _median(errors["sun_path"]), "deg"
            ),
            BenchRow(
                "sun", f"seed {seed}: time of day median error", _median(errors["minutes"]), "min"
            ),
        ]
    known = pooled["coverage"]
    return [
        BenchRow(
            "sun",
            "labels + direction 640x480",
            float(np.median(pooled["ms"])),
            "ms/frame",
            50.0,
            False,
        ),
        BenchRow(
            "sun", "ransac median error", float(np.median(pooled["ransac"])), "deg", 10.0, False
        ),
        BenchRow(
            "sun", "sun path median error", float(np.median(pooled["sun_path"])), "deg", 5.0, False
        ),
        BenchRow(
            "sun",
            "time of day median error",
            _median(pooled["minutes"]),
            "min",
            20.0,
            False,
        ),
        BenchRow(
            "sun", "label accuracy (labeled points)", float(np.mean(pooled["accuracy"])), "%", 95.0
        ),
        BenchRow("sun", "points labeled", float(np.mean(known)), "%"),
        *rows,
    ]


def _median(values: list[float]) -> float:
    """Median, or 1e9 when no frame gave a value (a miss, never a pass)."""
    return float(np.median(values)) if values else 1e9


def _measure(frames: int, seed: int) -> dict[str, list[float]]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_outdoor(out, generate_outdoor(OutdoorConfig(frames=frames), seed), progress=False)
        truth, meta = load_truth(out), load_outdoor(out)
        with open_recording(out / "recording.db3") as recording:
            stack = stack_pass(recording.frames(), recording.color_intrinsics)
    path = SunPath.from_place(meta)
    estimator = SunEstimator(stack.points, stack.luminances, path=path)
    x, y = stack.points.pixels.T
    errors: dict[str, list[float]] = {
        name: [] for name in ("ms", "ransac", "sun_path", "minutes", "accuracy", "coverage")
    }
    for i, luminance in enumerate(stack.luminances):
        start = time.perf_counter()
        result = estimator.estimate(luminance)
        errors["ms"].append(1000 * (time.perf_counter() - start))
        want = meta["frames"][i]
        errors["ransac"].append(_angle(result.ransac.direction, want["sun_direction"]))
        errors["sun_path"].append(_angle(result.best.direction, want["sun_direction"]))
        if result.time is not None:
            errors["minutes"].append(abs(result.time - want["unix_time"]) / 60)
        known = result.labels != 0
        lit = truth.visibility(i, 0)[y, x]
        errors["accuracy"].append(100 * np.mean((result.labels[known] == 1) == lit[known]))
        errors["coverage"].append(100 * np.mean(known))
    return errors
