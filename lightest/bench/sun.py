"""Outdoor mode: per-frame shadow labels + sun direction at 640x480, and its accuracy.

Two sets of recordings, both days of every kind: the tuned seeds, the days the estimator
was tuned on (the default northern summer day and :func:`varied_outdoor` days chosen for
what the default lacks), and the validation seeds, days drawn by :func:`varied_outdoor`
(any latitude, season, heading, ground, clouds) that nothing is ever tuned on; both are
held to the issue's targets.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from lightest.bench.table import BenchRow
from lightest.recordings import open_recording
from lightest.sun import SunEstimator, SunPath, stack_pass
from lightest.synth import (
    OutdoorConfig,
    generate_outdoor,
    load_outdoor,
    load_truth,
    varied_outdoor,
    write_outdoor,
)


def _angle(a: np.ndarray | None, b: list[float]) -> float:
    return 180.0 if a is None else float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


#: Outdoor recordings tuned on: different scenes, sun paths and exposure sequences.
SEEDS = (1, 2, 3)
#: :func:`varied_outdoor` days tuned on, chosen from their configs alone for the suns the
#: default day lacks: low (12-30 degrees) and behind the camera (24, 28, 35, 42, the
#: terminators on the silhouettes), in front of it (32), southern and cloudy (27, 32).
TUNED_VARIED = (24, 27, 28, 32, 35, 42)
#: Outdoor recordings never tuned on, each a :func:`varied_outdoor` day.
VALIDATION_SEEDS = (11, 12, 13)


def run(
    *,
    frames: int = 19,
    seeds: tuple[int, ...] = SEEDS,
    tuned_varied: tuple[int, ...] = TUNED_VARIED,
    validation_seeds: tuple[int, ...] = VALIDATION_SEEDS,
) -> list[BenchRow]:
    """Per-frame cost (the whole stack's estimate over its frames) and accuracy pooled over
    the frames of each set's recordings, plus each recording's own medians (unscored) so a
    bad scene is not hidden by the pool. "ransac" is RANSAC under the priors (sun above the
    ground, one day's path through the stack); "per-frame ransac" the paper's alone, 180
    degrees where a frame's boundary has too little support for a direction (the share of
    frames with one is a row of its own)."""
    tuned = [(seed, OutdoorConfig(frames=frames)) for seed in seeds]
    tuned += [(seed, varied_outdoor(seed, frames=frames)) for seed in tuned_varied]
    validation = [(seed, varied_outdoor(seed, frames=frames)) for seed in validation_seeds]
    pooled: dict[str, list[float]] = {}
    rows = _set_rows("tuned seeds", tuned, pooled) + _set_rows("validation seeds", validation)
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
            "sun", "label accuracy (labeled points)", float(np.mean(pooled["accuracy"])), "%", 95.0
        ),
        BenchRow("sun", "points labeled", float(np.mean(pooled["coverage"])), "%"),
        *rows,
    ]


def _set_rows(
    label: str,
    recordings: list[tuple[int, OutdoorConfig]],
    pooled: dict[str, list[float]] | None = None,
) -> list[BenchRow]:
    """The pooled accuracy rows of one set of recordings (``pooled`` gathers its errors),
    then each recording's medians."""
    pooled = {} if pooled is None else pooled
    rows = []
    for seed, config in recordings:
        errors = _measure(config, seed)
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
    ransac, path = pooled["ransac"], pooled["sun_path"]
    return [
        BenchRow(
            "sun",
            f"{label}: per-frame ransac (no priors) median error",
            _median(pooled["frame_ransac"]),
            "deg",
        ),
        BenchRow(
            "sun",
            f"{label}: per-frame ransac (no priors) p90 error",
            _p90(pooled["frame_ransac"]),
            "deg",
        ),
        BenchRow(
            "sun",
            f"{label}: per-frame ransac (no priors) frames with a direction",
            100 * float(np.mean(pooled["frame_found"])),
            "%",
        ),
        BenchRow("sun", f"{label}: ransac median error", _median(ransac), "deg", 10.0, False),
        BenchRow("sun", f"{label}: ransac p90 error", _p90(ransac), "deg", 25.0, False),
        BenchRow("sun", f"{label}: sun path median error", _median(path), "deg", 5.0, False),
        BenchRow("sun", f"{label}: sun path p90 error", _p90(path), "deg"),
        BenchRow(
            "sun",
            f"{label}: time of day median error",
            _median(pooled["minutes"]),
            "min",
            20.0,
            False,
        ),
        *rows,
    ]


def _median(values: list[float]) -> float:
    """Median, or 1e9 when no frame gave a value (a miss, never a pass)."""
    return float(np.median(values)) if values else 1e9


def _p90(values: list[float]) -> float:
    """90th percentile, or 1e9 as :func:`_median`."""
    return float(np.percentile(values, 90)) if values else 1e9


def _measure(config: OutdoorConfig, seed: int) -> dict[str, list[float]]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_outdoor(out, generate_outdoor(config, seed), progress=False)
        truth, meta = load_truth(out), load_outdoor(out)
        with open_recording(out / "recording.db3") as recording:
            stack = stack_pass(recording.frames(), recording.color_intrinsics)
    path = SunPath.from_place(meta)
    estimator = SunEstimator(stack.points, stack.luminances, path=path)
    x, y = stack.points.pixels.T
    names = (
        "ms",
        "frame_ransac",
        "frame_found",
        "ransac",
        "sun_path",
        "minutes",
        "accuracy",
        "coverage",
    )
    errors: dict[str, list[float]] = {name: [] for name in names}
    start = time.perf_counter()
    results = estimator.estimate_stack(stack.luminances, stack.timestamps)
    errors["ms"].append(1000 * (time.perf_counter() - start) / len(results))
    for i, result in enumerate(results):
        want = meta["frames"][i]
        errors["frame_ransac"].append(_angle(result.ransac.direction, want["sun_direction"]))
        errors["frame_found"].append(float(result.ransac.direction is not None))
        errors["ransac"].append(_angle(result.constrained.direction, want["sun_direction"]))
        errors["sun_path"].append(_angle(result.best.direction, want["sun_direction"]))
        if result.time is not None:
            errors["minutes"].append(abs(result.time - want["unix_time"]) / 60)
        known = result.labels != 0
        lit = truth.visibility(i, 0)[y, x]
        if known.any():  # a cloudy frame may label nothing
            errors["accuracy"].append(100 * np.mean((result.labels[known] == 1) == lit[known]))
        errors["coverage"].append(100 * np.mean(known))
    return errors
