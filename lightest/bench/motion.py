"""Lights that move steadily, then jump: the real-time targets under change (issue 22).

The ``lights`` suite's moving light loops about its home at up to ~10 m/s, a jump a frame.
Here the moving light runs along a level arc at 0.3-1 m/s for a second (a lamp carried
across a room), then is back home in the next segment (a jump), where the other lights
switch and dim as usual. Every frame of every recording counts in the per-frame figures.

Two sets of seeds: ``TUNED`` is the one any tuning may look at; ``HELD_OUT`` is never tuned
on and is reported beside it, since figures tuned on one set of synthetic scenes flatter
the estimator on others.

Each recording runs twice: through ``lightest estimate``'s path (every frame solved in
order, the solver bounded by ``--budget`` or not), and through ``lightest serve``'s
(:class:`~lightest.pipeline.background.LiveEstimator`: the solver in its own process, every
frame estimated at once from its latest lights), paced at the recording's 30 frames/s. The
live rows add how late after its frame was due each estimate was done; their per-frame
times leave out each recording's first frame, which the service solves before its clock
starts.
"""

from __future__ import annotations

import itertools
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.bench.lights import estimate_case
from lightest.bench.table import BenchRow
from lightest.evaluate import evaluate, frame_estimate, match_frame, merge
from lightest.pipeline import LIVE_BUDGET, EstimatorConfig, open_live, open_replay
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

if TYPE_CHECKING:
    from lightest.interfaces import LightEstimate
    from lightest.synth import Truth

#: Configurations (changes to the ``default`` preset), each rendered with every seed.
#: Three of them with lamps of 0-3 cm radius drawn per light (soft shadows), one with
#: points; three move a lamp along an arc about the scene, at its distance, and one carries
#: it along a line, nearer or farther.
CONFIGURATIONS: tuple[dict[str, Any], ...] = (
    {"lights": 1, "occluders": 2, "move_speed_mps": 0.3},
    {"lights": 2, "occluders": 3, "move_speed_mps": 0.6, "light_radius_m": (0.0, 0.03)},
    {"lights": 3, "occluders": 3, "move_speed_mps": 1.0, "light_radius_m": (0.0, 0.03)},
    {
        "lights": 2,
        "occluders": 3,
        "move_speed_mps": 0.8,
        "move_path": "line",
        "light_radius_m": (0.0, 0.03),
    },
)
#: The segments of every recording: a second of steady motion between short static parts.
SEGMENTS = {
    "reference_frames": 8,
    "static_frames": 10,
    "move_frames": 30,
    "switch_frames": 36,
    "dim_frames": 6,
}
TUNED = (101, 102)
HELD_OUT = (201, 202)

#: Within this of its settled position (m) a light that jumped counts as settled.
SETTLED_M = 0.05
#: Gate (m) of a moving light's estimate.
GATE_M = 0.5


@dataclass(frozen=True)
class Motion:
    """The moving light over one recording: its errors while it moves (m), how often its
    reported id changed then, the share of those frames it was found in; after its jump
    home, the error of the estimate in the frame of the jump (m; inf if none there), the
    frames until one was first reported within :data:`GATE_M` of home (``reported_after``,
    0 in the jump's frame; None if never) and its error (``reported_error``, inf if never),
    and the frames until it stayed within :data:`SETTLED_M` of where it settled (None if it
    never did). A live estimator that solves off the frame path reports a jump when its
    solver has seen it: ``first_error`` is the old position's until then, the
    ``reported_*`` fields tell how soon and how well the new one came."""

    errors: tuple[float, ...]
    id_changes: int
    found: float
    first_error: float
    settle_frames: int | None
    reported_after: int | None = None
    reported_error: float = np.inf


def moving_light(estimates: list[LightEstimate], truth: Truth) -> Motion:
    """How the estimates followed the moving light of ``truth``."""
    move = next(s for s in truth.segments if s.name == "move")
    switch = next(s for s in truth.segments if s.name == "switch")
    mover = move.light
    if mover is None:
        msg = "the recording's move segment moves no light"
        raise ValueError(msg)
    by_frame = {e.frame: e for e in estimates}
    errors: list[float] = []
    ids: list[int] = []
    for index in range(move.start, move.stop):
        state, estimate = truth.frames[index], by_frame[index]
        match = match_frame(state, frame_estimate(estimate), gate=GATE_M)
        for t, e in match.pairs:
            if state.lights[t].id == mover:
                light = estimate.lights[e]
                errors.append(float(np.linalg.norm(light.position - state.lights[t].position)))
                ids.append(light.id)
    changes = sum(a != b for a, b in itertools.pairwise(ids))
    # Back home at the switch segment's start, until the switched light goes off a third in.
    window = range(switch.start, switch.start + (switch.stop - switch.start) // 3)
    home = np.asarray(truth.frames[switch.start].lights[mover].position, dtype=np.float64)
    nearest = []
    for index in window:
        found = [x.position for x in by_frame[index].lights]
        near = [p for p in found if np.linalg.norm(p - home) <= GATE_M]
        nearest.append(min(near, key=lambda p: np.linalg.norm(p - home)) if near else None)
    first = np.inf if nearest[0] is None else float(np.linalg.norm(nearest[0] - home))
    seen = [(k, p) for k, p in enumerate(nearest) if p is not None]
    after = seen[0][0] if seen else None
    reported = float(np.linalg.norm(seen[0][1] - home)) if seen else np.inf
    settle = None
    if nearest[-1] is not None:
        settled = nearest[-1]
        away = [p is None or np.linalg.norm(p - settled) > SETTLED_M for p in nearest]
        settle = max((k + 1 for k, out in enumerate(away) if out), default=0)
    found_share = len(errors) / max(1, move.stop - move.start)
    return Motion(tuple(errors), changes, found_share, first, settle, after, reported)


def _rows(label: str, motions: list[Motion], ms: list[float], evaluation: Any) -> list[BenchRow]:
    errors = [e for m in motions for e in m.errors]
    never = [m for m in motions if m.settle_frames is None]
    settle = max((m.settle_frames or 0 for m in motions), default=0)
    summary = evaluation.summary()

    def row(case: str, value: float, unit: str, target: float | None, higher: bool) -> BenchRow:
        return BenchRow("motion", f"{label}: {case}", value, unit, target, higher)

    return [
        row("per-frame median (all frames)", float(np.median(ms)), "ms", 16.0, False),
        row("per-frame p99 (all frames)", float(np.percentile(ms, 99)), "ms", 33.0, False),
        row("moving light error (median)", float(np.median(errors)), "m", 0.05, False),
        row("moving light found", 100 * float(np.mean([m.found for m in motions])), "%", 90, True),
        row("id changes of a moving light (max)", max(m.id_changes for m in motions), "", 0, False),
        row(
            "first estimate after a jump (max)",
            max(m.first_error for m in motions),
            "m",
            0.15,
            False,
        ),
        row(
            "first estimate after a jump, once reported (max)",
            max(m.reported_error for m in motions),
            "m",
            0.15,
            False,
        ),
        row(
            "frames until a jump is reported (max)",
            max((m.reported_after for m in motions if m.reported_after is not None), default=0),
            "frames",
            None,
            False,
        ),
        row(
            f"frames to within {SETTLED_M * 100:g} cm of settled (max)", settle, "frames", 10, False
        ),
        row("jumps that never settled", len(never), "", 0, False),
        row("jitter over static segments (max)", summary["max_jitter_m"], "m", 0.01, False),
        row(
            "median position error, all lights",
            summary["median_position_error_m"],
            "m",
            0.05,
            False,
        ),
        row("precision", summary["precision"], "", 0.95, True),
        row("recall", summary["recall"], "", 0.95, True),
    ]


def live_case(
    recording: Path, *, config: EstimatorConfig
) -> tuple[list[LightEstimate], list[float], list[float]]:
    """``lightest serve``'s estimates of every non-reference frame, paced at the recording's
    clock from the end of the first frame's: the estimates, each frame's ms after the first,
    and how late (ms) after its frame was due each estimate was done."""
    with open_replay(recording) as replay:
        scene, frames = replay.scene, list(replay.frames(depth=False))
        intrinsics = replay.recording.color_intrinsics
    with open_live(scene, intrinsics, config) as live:
        estimates = [live.estimate(frames[0])]
        started = time.monotonic() - frames[0].timestamp
        late = []
        for frame in frames[1:]:
            due = started + frame.timestamp
            time.sleep(max(0.0, due - time.monotonic()))
            estimates.append(live.estimate(frame))
            late.append(1e3 * (time.monotonic() - due))
    return estimates, [e.timing_ms["total"] for e in estimates[1:]], late


def _recordings(tmp: Path, seeds: tuple[int, ...]) -> list[tuple[Path, Path, Path]]:
    """(recording, its truth's folder, its shadow-map cache) of each seed and configuration."""
    out = []
    for seed in seeds:
        for k, changes in enumerate(CONFIGURATIONS):
            config = PRESETS["default"].replace(**SEGMENTS, **changes)
            folder = tmp / f"seed{seed}-{k}"
            recording = write_synth(
                folder, generate_scene(config, seed), fmt="folder", progress=False
            )
            out.append((recording, folder, tmp / f"cache{seed}-{k}"))
    return out


def run(*, tuned: tuple[int, ...] = TUNED, held_out: tuple[int, ...] = HELD_OUT) -> list[BenchRow]:
    """The suite's rows: ``estimate``'s path (its defaults: unbounded), then ``serve``'s
    (its default budget), on each set of seeds."""
    rows: list[BenchRow] = []
    with tempfile.TemporaryDirectory(prefix="lightest-bench-motion-") as tmp:
        for label, seeds in (("tuned seeds", tuned), ("held-out seeds", held_out)):
            cases = _recordings(Path(tmp), seeds)
            seeds_text = f"{label} {', '.join(map(str, seeds))}"
            for live in (False, True):
                motions, ms, late, evaluations = [], [], [], []
                for recording, folder, cache in cases:
                    config = EstimatorConfig(cache_dir=cache)
                    if live:
                        config = config.with_budget(LIVE_BUDGET)
                        estimates, frame_ms, frame_late = live_case(recording, config=config)
                        late.extend(frame_late)
                    else:
                        estimates, _, frame_ms = estimate_case(recording, config=config)
                    truth = load_truth(folder)
                    motions.append(moving_light(estimates, truth))
                    evaluations.append(evaluate(estimates, truth))
                    ms.extend(frame_ms)
                path = "serve" if live else "estimate"
                rows += _rows(f"{path}, {seeds_text}", motions, ms, merge(evaluations))
                if live:
                    rows.append(
                        BenchRow(
                            "motion",
                            f"{path}, {seeds_text}: lights done after due (p99)",
                            float(np.percentile(late, 99)),
                            "ms",
                            50.0,
                            False,
                        )
                    )
    return rows
