"""Light-estimation accuracy and speed on synthetic recordings with exact truth (issue 4).

Renders a fixed suite of 24 short 640x480 recordings (light count, occluders, tint and
exposure wander varied, each configuration with four seeds), estimates every frame with the
default :class:`LightEstimator` (frames decoded ahead, see :func:`estimate_case`), and scores
the pooled estimates with :func:`lightest.evaluate.evaluate`. Shadow maps are rendered into a
fresh cache, so the set-up time includes them. Then set-up and per-frame cost against the
number of candidate lights and the solver's resolution on the first recording.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.bench.table import BenchRow
from lightest.evaluate import evaluate, merge
from lightest.pipeline import EstimatorConfig, LightEstimator, open_replay
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

if TYPE_CHECKING:
    from collections.abc import Iterable

    from lightest.evaluate import Evaluation
    from lightest.interfaces import RGBDFrame


@dataclass(frozen=True)
class Case:
    """One recording of the suite: a seed and the changes to the ``default`` preset."""

    seed: int
    changes: dict[str, Any]

    @property
    def name(self) -> str:
        options = ", ".join(f"{k}={v}" for k, v in self.changes.items())
        return f"seed {self.seed}" + (f" ({options})" if options else "")


#: The suite's configurations, each rendered with four seeds (``seed`` + 0, 10, 20, 30):
#: estimates swing with small perturbations. Over six recordings alone the pooled median
#: position error moved by 1-3 cm between equally sound variants, and the last twelve
#: seeds, held out while the first twelve were the suite, put the slowest follow at 14
#: frames where the first twelve said 9.
CONFIGURATIONS = (
    (11, {"lights": 1, "occluders": 1, "tint": False, "exposure_jitter": 0.0}),
    (12, {"lights": 2, "occluders": 3}),
    (13, {"lights": 3, "occluders": 4}),
    (14, {"lights": 2, "occluders": 2, "exposure_jitter": 0.4, "tint": False}),
    (15, {"lights": 1, "occluders": 5}),
    (16, {"lights": 3, "occluders": 3, "tint": False, "exposure_jitter": 0.1}),
)
#: Each configuration's seeds, as offsets from its own.
SEED_OFFSETS = (0, 10, 20, 30)
#: Short recordings (every segment present), ~20 s each to render and estimate.
CASES = tuple(
    Case(seed + offset, changes) for offset in SEED_OFFSETS for seed, changes in CONFIGURATIONS
)

#: Candidate counts of the cost sweep.
CANDIDATES = (256, 512, 1024, 2048, 4096)
#: Solver grids of the resolution sweep: ratio samples pooled ``pool`` x ``pool``.
POOLS = (1, 2, 4)

#: Issue 4 targets: (row name, Evaluation property or timing, unit, target, higher is better).
ACCURACY = (
    ("median position error, lights 1.2-3 m", "median_position_error_m", "m", 0.05, False),
    ("detection precision (0.5 m gate)", "precision", "", 0.95, True),
    ("detection recall (0.5 m gate)", "recall", "", 0.95, True),
    ("intensity MAE (matched lights)", "intensity_mae", "share", 0.05, False),
    ("ambient MAE", "ambient_mae", "share", 0.05, False),
    ("jitter over static segments (max)", "max_jitter_m", "m", 0.01, False),
    ("frames to follow a move/switch (max)", "max_response_frames", "frames", 3, False),
    ("CCT error, tinted lights (median)", "median_cct_error_k", "K", 300.0, False),
)

#: What the position error is made of (no targets): the same lights' distance from the
#: plane centre (unsigned, then signed) and direction seen from it.
POSITION_PARTS = (
    ("position error: distance from centre (median)", "median_distance_error_m", "m"),
    ("position error: distance bias (median signed)", "distance_bias_m", "m"),
    ("position error: direction from centre (median)", "median_direction_error_deg", "deg"),
)
#: How still a light holds while others change (no target: the issue's jitter is over
#: static segments), per (segment, light): RMS distance to its mean position.
STILL_SPREAD = (
    ("spread of a still light while others change (median)", "median_still_spread_m", "m"),
    ("spread of a still light while others change (max)", "max_still_spread_m", "m"),
)


#: Percentiles reported of the frames that refined, which the p99 falls among.
REFINING_PERCENTILES = (5, 50, 95)

#: Per-frame stages reported with their medians (``timing_ms`` keys of an estimate).
STAGES = ("ratio", "select", "refine", "intensities", "color")


def estimate_case(
    recording: Path, *, config: EstimatorConfig, decode_ahead: bool = True
) -> tuple[list[Any], float, list[float]]:
    """Estimates of every non-reference frame, set-up seconds and per-frame ms.

    ``decode_ahead``: every frame is decoded before the first estimate, as a camera delivers
    decoded frames. Replay decodes on the other core while the estimator runs, and on this
    2-core machine that slows the estimate itself, memory and caches being shared: the 90th
    percentile of the held frames of three suite recordings took 21-26 ms so, 14-21 ms
    decoded ahead (four runs each). False measures it that way.
    """
    with open_replay(recording) as replay:
        frames: Iterable[RGBDFrame] = replay.frames(depth=False)
        if decode_ahead:
            frames = list(frames)
        intrinsics = replay.recording.color_intrinsics
        start = time.perf_counter()
        with LightEstimator(replay.scene, intrinsics, config=config) as estimator:
            setup_s = time.perf_counter() - start
            estimates = [estimator.estimate(f) for f in frames]
    return estimates, setup_s, [e.timing_ms["total"] for e in estimates]


def _timing_rows(
    case: str,
    setup_s: list[float],
    frame_ms: list[float],
    stages: list[dict[str, float]],
    held: list[bool],
) -> list[BenchRow]:
    """Per-frame median and p99, set-up, then each stage's median, how often the costly
    refinement ran (a new, moved or switched light: the p99 is those frames), how often a
    scene unchanged but in the depth of its shadows skipped the selection, and how long the
    frames that refined took."""
    median, p99 = np.median(frame_ms), np.percentile(frame_ms, 99)
    rows = [
        BenchRow("lights", f"{case} per-frame median", median, "ms", 16.0, False),
        BenchRow("lights", f"{case} per-frame p99", p99, "ms", 33.0, False),
        BenchRow("lights", f"{case} set-up (median)", np.median(setup_s), "s", 3.0, False),
    ]
    for stage in STAGES:
        value = float(np.median([timing.get(stage, 0.0) for timing in stages]))
        rows.append(BenchRow("lights", f"{case} stage {stage} (median)", value, "ms", None, False))
    refined = np.array([timing.get("refine", 0.0) > 0 for timing in stages], dtype=bool)
    rows.append(
        BenchRow("lights", f"{case} frames that refined", 100 * refined.mean(), "%", None, False)
    )
    rows.append(BenchRow("lights", f"{case} frames held", 100 * np.mean(held), "%", None, False))
    if refined.any():
        refining = np.asarray(frame_ms)[refined]
        for q in REFINING_PERCENTILES:
            value = float(np.percentile(refining, q))
            label = f"{case} refining frames ({q}th percentile)"
            rows.append(BenchRow("lights", label, value, "ms", None, False))
    return rows


def _cost_rows(recording: Path, tmp: Path) -> list[BenchRow]:
    """Set-up and per-frame median of ``recording`` over the candidate and resolution sweeps
    (a configuration in both, the default, is measured once), and the default's per-frame
    median with the recording decoded beside it."""
    scale = EstimatorConfig().ratio.scale
    sweep = [(f"{count} candidates", EstimatorConfig(candidates=count)) for count in CANDIDATES]
    sweep += [
        (f"1/{round(pool / scale)} resolution (pool {pool})", EstimatorConfig(pool=pool))
        for pool in POOLS
    ]
    # Each configuration's cache directory, set-up seconds and per-frame median.
    measured: dict[EstimatorConfig, tuple[Path, float, float]] = {}
    rows = []
    for label, config in sweep:
        if config not in measured:
            cache = tmp / f"sweep{len(measured)}"
            _, setup_s, ms = estimate_case(
                recording, config=dataclasses.replace(config, cache_dir=cache)
            )
            measured[config] = (cache, setup_s, float(np.median(ms)))
        _, setup_s, median_ms = measured[config]
        rows.append(BenchRow("lights", f"{label}: set-up", setup_s, "s", None, False))
        rows.append(BenchRow("lights", f"{label}: per-frame median", median_ms, "ms", None, False))
    # The default again, from its cached maps, with the recording decoded beside the
    # estimates (see estimate_case).
    default = EstimatorConfig()
    cached = dataclasses.replace(default, cache_dir=measured[default][0])
    _, _, ms = estimate_case(recording, config=cached, decode_ahead=False)
    label = f"{default.candidates} candidates, replay decoding beside"
    rows.append(BenchRow("lights", f"{label}: per-frame median", np.median(ms), "ms", None, False))
    return rows


def run(*, cases: tuple[Case, ...] = CASES) -> list[BenchRow]:
    """Accuracy rows over the pooled suite, its timings, per-recording rows, candidate sweep."""
    rows: list[BenchRow] = []
    evaluations: list[Evaluation] = []
    setups: list[float] = []
    frame_ms: list[float] = []
    stages: list[dict[str, float]] = []
    held: list[bool] = []
    with tempfile.TemporaryDirectory(prefix="lightest-bench-lights-") as tmp:
        paths = []
        for case in cases:
            scene = generate_scene(PRESETS["default"].replace(**case.changes), case.seed)
            out = Path(tmp) / f"seed{case.seed}"
            paths.append(write_synth(out, scene, fmt="folder", progress=False))
            config = EstimatorConfig(cache_dir=Path(tmp) / f"cache{case.seed}")
            estimates, setup_s, ms = estimate_case(paths[-1], config=config)
            evaluation = evaluate(estimates, load_truth(out))
            evaluations.append(evaluation)
            setups.append(setup_s)
            frame_ms.extend(ms)
            stages.extend(e.timing_ms for e in estimates)
            held.extend(e.held for e in estimates)
            rows.append(
                BenchRow(
                    "lights",
                    f"{case.name}: recall / precision",
                    evaluation.recall,
                    f"/ {evaluation.precision:.2f}",
                )
            )
        pooled = merge(evaluations)
        summary = pooled.summary()
        accuracy = [
            BenchRow("lights", name, summary[key], unit, target, higher)
            for name, key, unit, target, higher in ACCURACY
        ]
        parts, still = (
            [
                BenchRow("lights", name, getattr(pooled, key), unit, None, False)
                for name, key, unit in figures
            ]
            for figures in (POSITION_PARTS, STILL_SPREAD)
        )
        accuracy[1:1] = parts
        accuracy[-2:-2] = still
        timings = _timing_rows(f"{len(cases)} recordings", setups, frame_ms, stages, held)
        rows[:0] = [*accuracy, *timings]
        rows += _cost_rows(paths[0], Path(tmp))
    return rows
