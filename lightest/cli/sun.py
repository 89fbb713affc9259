"""``lightest sun RECORDING --out sun.jsonl``: shadow labels and sun direction per frame."""

from __future__ import annotations

import argparse
import contextlib
import json
from datetime import UTC, date, datetime
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lightest.atomic import atomic_path
from lightest.cli import UsageError
from lightest.cli.options import (
    CREATED,
    MANIFESTED,
    OutputFolder,
    finite_number,
    writable_file,
    writable_folder,
)
from lightest.geometry import GeometryError, scene_geometry
from lightest.pipeline import SetupError
from lightest.ratio import save_npy, save_png
from lightest.recordings import open_recording
from lightest.sun import (
    SHADOW,
    SUNLIT,
    SunEstimator,
    SunPath,
    dense_shadow_map,
    grid_to_pixels,
    stack_pass,
)

if TYPE_CHECKING:
    from collections.abc import Iterable

    from lightest.interfaces import Intrinsics, RGBDFrame
    from lightest.sun import FrameSun, ScenePoints

#: RGB the dense shadow picture blends shadowed pixels towards.
SHADOW_TINT = np.array([40.0, 60.0, 255.0])


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "sun",
        help="outdoor mode: shadow labels and sun direction of a static camera's day",
        description=(
            "Label every scene point sunlit or shadowed in each frame by ratio-of-ratios votes "
            "(robust to auto-exposure), find attached-shadow boundaries and estimate the "
            "direction towards the sun (color camera optical frame) by RANSAC with the sun above "
            "the ground and on one day's path through the stack (frame_sun_direction: the "
            "frame's RANSAC alone), or along the day's sun path with --lat/--lon/--date/--north "
            "at one clock offset for the stack, which also gives the time of day. "
            "With --shadows or --viz the labels are also made dense (matting Laplacian at the "
            "label grid, following the frame's color edges) and each line gains "
            "shadow_fraction, the soft share of the scene points in shadow. The output paths "
            "are checked before any work; " + CREATED + "."
        ),
    )
    parser.add_argument("recording", help="recording file or folder")
    parser.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        type=Path,
        help="JSON lines output (" + CREATED + ")",
    )
    parser.add_argument(
        "--lat", type=finite_number(-90, 90), metavar="D", help="latitude (degrees north)"
    )
    parser.add_argument("--lon", type=finite_number(), metavar="D", help="longitude (degrees east)")
    parser.add_argument(
        "--date",
        type=_day,
        metavar="YYYY-MM-DD",
        help="the calendar day at --lon: its mean solar day, local midnight to midnight, not "
        "the UTC date (also 2026/06/21, 21.06.2026, 21 June 2026, June 21 2026)",
    )
    parser.add_argument(
        "--north",
        type=_vector,
        metavar="X,Y,Z",
        help="north, camera frame (e.g. --north -0.34,0.70,-0.63)",
    )
    parser.add_argument(
        "--up", type=_vector, metavar="X,Y,Z", help="up, camera frame (default: ground normal)"
    )
    parser.add_argument(
        "--shadows",
        metavar="DIR",
        type=Path,
        help="dense shadow maps at color resolution: DIR/shadow_NNNNN.npy (float32 in [0, 1], "
        "1 sunlit, 0 shadow) and DIR/shadow_NNNNN.png (8-bit grey, 255 sunlit); NNNNN is "
        "the 0-based frame index; " + MANIFESTED,
    )
    parser.add_argument(
        "--viz",
        metavar="DIR",
        type=Path,
        help="boundary, inlier, relit and dense-shadow PNGs; " + MANIFESTED,
    )
    parser.set_defaults(run=run)


#: The ways of writing a day that :func:`_day` takes besides ISO's; none where day and
#: month could swap (01/02/2026).
DAY_FORMATS = ("%Y/%m/%d", "%d.%m.%Y", "%d %B %Y", "%B %d %Y", "%d %b %Y", "%b %d %Y")


def _day(text: str) -> date:
    """A calendar day as a user writes it; argparse reports errors."""
    cleaned = text.strip().replace(",", "")
    with contextlib.suppress(ValueError):
        return date.fromisoformat(cleaned)
    for form in DAY_FORMATS:
        with contextlib.suppress(ValueError):
            return datetime.strptime(cleaned, form).date()
    msg = f"expected a day such as 2026-06-21, got {text!r}"
    raise argparse.ArgumentTypeError(msg)


def _vector(text: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        values = np.zeros(0)
    if values.shape != (3,) or not np.linalg.norm(values) > 0:
        msg = f"expected X,Y,Z (non-zero), got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return values


def _sun_path(
    args: argparse.Namespace, depth: np.ndarray, intrinsics: Intrinsics
) -> SunPath | None:
    given = [args.lat, args.lon, args.date, args.north]
    if all(v is None for v in given):
        return None
    if any(v is None for v in given):
        msg = "the sun path needs all of --lat, --lon, --date and --north"
        raise UsageError(msg)
    up = args.up
    if up is None:
        up = scene_geometry(depth, intrinsics).plane.normal
    try:
        return SunPath.from_vectors(args.lat, args.lon, args.date, args.north, up)
    except ValueError as err:
        raise UsageError(str(err)) from err


def run(args: argparse.Namespace) -> int:
    writable_file(args.out, "--out")
    writable_folder(args.shadows, "--shadows")
    writable_folder(args.viz, "--viz")
    with open_recording(args.recording) as recording:
        try:
            stack = stack_pass(recording.frames(), recording.color_intrinsics)
            path = _sun_path(args, stack.depth, recording.color_intrinsics)
        except GeometryError as err:  # no depth, no plane: the recording's, not the code's
            raise SetupError(f"{recording.path}: {err}") from err
        estimator = SunEstimator(stack.points, stack.luminances, path=path)
        results = estimator.estimate_stack(stack.luminances, stack.timestamps)
        fractions: list[float | None] = [None] * len(results)
        if args.shadows or args.viz:
            with contextlib.ExitStack() as folders:
                shadows: OutputFolder | None = None
                viz: OutputFolder | None = None
                if args.shadows:
                    shadows = folders.enter_context(OutputFolder(args.shadows, args.command_line))
                if args.viz:
                    viz = folders.enter_context(OutputFolder(args.viz, args.command_line))
                fractions = _dense_outputs(
                    recording.frames(), stack.points, results, shadows=shadows, viz=viz
                )
        with atomic_path(args.out) as tmp, tmp.open("w", encoding="utf-8") as stream:
            lines = zip(stack.indices, stack.timestamps, results, fractions, strict=True)
            for index, stamp, result, fraction in lines:
                stream.write(json.dumps(_record(index, stamp, result, fraction)) + "\n")
                stream.flush()
    print(f"sun         {args.out} ({len(results)} frames, {'sun path' if path else 'ransac'})")
    return 0


def _dense_outputs(
    frames: Iterable[RGBDFrame],
    points: ScenePoints,
    results: list[FrameSun],
    *,
    shadows: OutputFolder | None,
    viz: OutputFolder | None,
) -> list[float | None]:
    """Each frame's dense sun map, written to ``shadows`` and drawn in ``viz`` (either may be
    None); returns the soft share of the scene points in shadow per frame."""
    fractions: list[float | None] = []
    for frame in frames:
        result = results[frame.index]
        grid_map = dense_shadow_map(points, result.labels, frame.color)
        fractions.append(round(1.0 - float(grid_map.ravel()[points.index].mean()), 4))
        height, width = frame.color.shape[:2]
        sun_map = grid_to_pixels(grid_map, points.stride, (width, height))
        if shadows is not None:
            stem = f"shadow_{frame.index:05d}"
            save_npy(shadows.file(f"{stem}.npy"), sun_map)
            save_png(shadows.file(f"{stem}.png"), np.rint(255 * sun_map).astype(np.uint8))
        if viz is not None:
            _draw(viz, frame, points, result, sun_map)
    return fractions


def _record(
    index: int, stamp: float, result: FrameSun, shadow_fraction: float | None
) -> dict[str, object]:
    best = result.best
    record: dict[str, object] = {
        "frame": index,
        "timestamp": stamp,
        "sun_direction": _listed(best.direction),
        "inliers": best.inliers,
        "method": "sun_path" if best is result.path else "ransac",
        "frame_sun_direction": _listed(result.ransac.direction),
    }
    if shadow_fraction is not None:
        record["shadow_fraction"] = shadow_fraction
    if result.time is not None:
        record["estimated_time_utc"] = datetime.fromtimestamp(result.time, UTC).isoformat()
    return record


def _listed(direction: np.ndarray | None) -> list[float] | None:
    return None if direction is None else [float(v) for v in direction]


def _draw(
    viz: OutputFolder, frame: RGBDFrame, points: ScenePoints, result: FrameSun, sun_map: np.ndarray
) -> None:
    """Labels (red sun, blue shadow), boundary points (white), inliers (green), the point
    cloud shaded by the estimated sun (Lambertian plus a little ambient), and the frame
    darkened and tinted blue by the dense shadow map."""
    overlay = (frame.color // 2).copy()
    x, y = points.pixels[:, 0], points.pixels[:, 1]
    overlay[y[result.labels == SUNLIT], x[result.labels == SUNLIT]] = (255, 60, 60)
    overlay[y[result.labels == SHADOW], x[result.labels == SHADOW]] = (60, 60, 255)
    boundary = result.boundary.index
    overlay[y[boundary], x[boundary]] = (255, 255, 255)
    inliers = boundary[result.best.inlier_mask]
    overlay[y[inliers], x[inliers]] = (0, 255, 0)
    save_png(viz.file(f"boundary_{frame.index:05d}.png"), overlay)
    relit = np.zeros_like(frame.color)
    if result.best.direction is not None:
        shade = 0.15 + 0.85 * np.clip(points.normals @ result.best.direction, 0.0, 1.0)
        relit[y, x] = (255 * shade[:, None]).astype(np.uint8)
    save_png(viz.file(f"relit_{frame.index:05d}.png"), relit)
    shadow = 1.0 - sun_map[..., None]
    tinted = frame.color * (1.0 - 0.6 * shadow) + 0.3 * shadow * SHADOW_TINT
    save_png(viz.file(f"dense_{frame.index:05d}.png"), np.clip(tinted, 0, 255).astype(np.uint8))
