"""``lightest estimate RECORDING``: point lights and ambient of every frame, as JSON lines."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from lightest.atomic import atomic_lines
from lightest.cli.options import (
    CREATED,
    MANIFESTED,
    OutputFolder,
    add_budget_argument,
    add_recording_arguments,
    add_rerun_argument,
    check_rerun,
    open_replay_of,
    positive_count,
    writable_file,
    writable_folder,
)
from lightest.pipeline import LIVE_BUDGET, EstimatorConfig, LightEstimator, open_live
from lightest.ratio import save_png
from lightest.solve import SelectConfig
from lightest.viz import draw_shadow_contours, light_color, plot_series
from lightest.viz.rerun import RunLog

if TYPE_CHECKING:
    import argparse

    from lightest.interfaces import LightEstimate


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "estimate",
        help="estimate point lights (position, intensity, color) and ambient per frame",
        description=(
            "Set up once (reference image, main plane, occluder mesh, candidate lights and "
            "their shadow maps, cached), then for each frame write one JSON object to --out: "
            '{"frame", "timestamp", "lights": [{"id", "position" [x, y, z] m in the color '
            'camera optical frame, "intensity", "color", "cct_k", "correlation"}], "ambient", '
            '"ambient_color", "held" (true: the scene had not changed but in the depth of its '
            "shadows, the lights are the previous frame's, intensities and colors fitted "
            'anew), "timing_ms"}. Reference '
            "frames produce no line. Lines are flushed as they come, into a temporary "
            ".NAME.PID.XXXXXXXX.partial beside --out that takes the final name when the run "
            "ends and is removed if it fails or is stopped (SIGINT: exit 130, SIGTERM: 143). "
            "The output paths are checked before any work; " + CREATED + "."
        ),
    )
    add_recording_arguments(parser)
    parser.add_argument(
        "--out", metavar="FILE", required=True, type=Path, help="lights.jsonl (" + CREATED + ")"
    )
    parser.add_argument(
        "--viz",
        metavar="DIR",
        type=Path,
        help="write lights_NNNNN.png (shadow contours per light) and intensities.png; "
        + MANIFESTED,
    )
    parser.add_argument(
        "--max-lights",
        type=int,
        default=SelectConfig.max_lights,
        metavar="N",
        help="most lights per frame (default: %(default)s)",
    )
    parser.add_argument(
        "--candidates",
        type=int,
        default=EstimatorConfig.candidates,
        metavar="N",
        help="candidate lights above the plane (default: %(default)s)",
    )
    parser.add_argument(
        "--pool",
        type=int,
        default=EstimatorConfig.pool,
        metavar="N",
        help="solve on N x N blocks of ratio samples: about N² times cheaper per frame, "
        "measured less accurate (default: %(default)s)",
    )
    parser.add_argument(
        "--no-refine", action="store_true", help="keep positions on the candidate grid"
    )
    add_budget_argument(parser)
    parser.add_argument(
        "--lag",
        type=positive_count,
        metavar="FRAMES",
        help="estimate every frame at once as `lightest serve` does, from the lights the "
        "solver, in its own process, found FRAMES frames earlier: it takes every FRAMES-th "
        "frame, and its lights are used from FRAMES frames later on (a frame waits only "
        "when it falls behind), so a run still repeats exactly. The solver's budget is then "
        f"--budget, default {LIVE_BUDGET}",
    )
    parser.add_argument(
        "--cache", metavar="DIR", type=Path, help="shadow-map cache folder (" + CREATED + ")"
    )
    add_rerun_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def estimate_line(estimate: LightEstimate) -> dict[str, Any]:
    """The JSON object of one frame (the line format other tools read)."""
    line = estimate.to_dict()
    line["timing_ms"] = {k: round(v, 3) for k, v in estimate.timing_ms.items()}
    return line


def run(args: argparse.Namespace) -> int:
    if args.max_lights < 0 or args.candidates < 1 or args.pool < 1:
        from lightest.cli import UsageError

        msg = "--max-lights must be >= 0, --candidates and --pool >= 1"
        raise UsageError(msg)
    writable_file(args.out, "--out")
    writable_folder(args.viz, "--viz")
    writable_folder(args.cache, "--cache")
    check_rerun(args.rerun)
    config = EstimatorConfig(
        candidates=args.candidates,
        refine=not args.no_refine,
        pool=args.pool,
        cache_dir=args.cache,
    )
    budget = LIVE_BUDGET if args.lag is not None and args.budget is None else args.budget
    if budget is not None:
        config = config.with_budget(budget)
    config = config.with_max_lights(args.max_lights)
    with open_replay_of(args) as replay:
        history: list[LightEstimate] = []
        intrinsics = replay.recording.color_intrinsics
        with contextlib.ExitStack() as stack:
            if args.lag is None:
                estimator = stack.enter_context(
                    LightEstimator(replay.scene, intrinsics, config=config)
                )
                estimate_frame = estimator.estimate
            else:
                live = stack.enter_context(
                    open_live(replay.scene, intrinsics, config, lag=args.lag)
                )
                estimator, estimate_frame = live.estimator, live.estimate
            viz = None
            if args.viz:
                viz = stack.enter_context(OutputFolder(args.viz, args.command_line))
            rerun = None
            if args.rerun is not None:
                name = f"lightest estimate {Path(args.recording).name}"
                rerun = stack.enter_context(RunLog(args.rerun, name=name))
                rerun.scene(estimator)
            out = stack.enter_context(atomic_lines(args.out))
            frames = tqdm(
                replay.frames(depth=False),
                total=len(replay),
                desc="lightest estimate",
                unit="frame",
                disable=args.quiet,
            )
            for frame in frames:
                estimate = estimate_frame(frame)
                out.write(json.dumps(estimate_line(estimate)) + "\n")
                out.flush()
                history.append(estimate)
                if viz is not None:
                    picture = draw_shadow_contours(
                        frame.color,
                        estimator.shadow_masks(estimate),
                        [light.id for light in estimate.lights],
                    )
                    save_png(viz.file(f"lights_{frame.index:05d}.png"), picture)
                if rerun is not None:
                    rerun.frame(estimator, frame, estimate)
            if viz is not None and history:
                save_png(viz.file("intensities.png"), intensity_plot(history))
    totals = [e.timing_ms["total"] for e in history]
    timing = ""
    if totals:
        timing = (
            f", median {np.median(totals):.1f} ms per frame, p99 {np.percentile(totals, 99):.1f} ms"
        )
        if budget is None:  # the unbounded path: its p99 is the frames that refined
            refined = sum(e.timing_ms.get("refine", 0.0) > 0 for e in history)
            timing += (
                f" ({refined} frames refined lights to the end, which `serve` never waits for)"
            )
    print(f"wrote {len(history)} estimates to {args.out}{timing}")
    return 0


def intensity_plot(history: list[LightEstimate]) -> np.ndarray:
    """Intensities of each light id and the ambient over the frames (the paper's Fig. 4)."""
    frames = [e.frame for e in history]
    ids = sorted({light.id for e in history for light in e.lights})
    series: dict[str, tuple[list[float], tuple[int, int, int]]] = {
        "ambient": ([e.ambient for e in history], (90, 90, 90))
    }
    for light_id in ids:
        values = []
        for e in history:
            match = [light.intensity for light in e.lights if light.id == light_id]
            values.append(match[0] if match else float("nan"))
        series[f"light {light_id}"] = (values, light_color(light_id))
    return plot_series(frames, series, title="estimated intensities (share of full light)")
