"""``lightest ratio RECORDING``: the illumination-ratio map of every frame, as .npy and .png."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from lightest.cli import UsageError
from lightest.geometry import GeometryError, average_depth, scene_geometry
from lightest.ratio import (
    VARIANTS,
    RatioConfig,
    RatioEstimator,
    find_reference_frames,
    load_reference_image,
    mean_color,
    ratio_image,
    save_npy,
    save_png,
)
from lightest.ratio.reference import IMAGE_SUFFIXES
from lightest.recordings import open_recording

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt


#: Depth frames whose median gives the geometry (the first ones of the chosen range).
GEOMETRY_FRAMES = 15


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "ratio",
        help="write the illumination-ratio map (shadows on the main plane) of each frame",
        description=(
            "Find the main plane once (median depth of the reference frames), then write for "
            "each frame DIR/ratio_NNNNN.npy (float32 ratio per color pixel: 1 lit, <1 shadowed, "
            "NaN off the plane or unmatched) and DIR/ratio_NNNNN.png (background red, "
            "occluders blue, ratio grey, unmatched green); NNNNN is the 0-based frame index."
        ),
    )
    parser.add_argument("recording", help="recording file or folder")
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--reference-frames",
        metavar="A:B",
        type=frame_range,
        help="near-ambient frames A..B-1 averaged into the reference (default: truth.json)",
    )
    source.add_argument(
        "--reference", metavar="PATH", help="reference image file, or a recording to average"
    )
    parser.add_argument("--out", metavar="DIR", required=True, type=Path, help="output folder")
    parser.add_argument("--frames", metavar="A:B", type=frame_range, help="frames to process")
    parser.add_argument(
        "--geometry-frames",
        metavar="A:B",
        type=frame_range,
        help="frames whose median depth gives the plane (default: the reference frames, "
        "else the first frames)",
    )
    parser.add_argument(
        "--variant",
        choices=VARIANTS,
        default=RatioConfig.variant,
        help="voting scheme (default: %(default)s)",
    )
    parser.add_argument(
        "--dense", action="store_true", help="fill unmatched pixels (matting Laplacian)"
    )
    parser.add_argument("--eps-r", type=float, default=RatioConfig.eps_r, help="CIELAB match")
    parser.add_argument("--eps-l", type=float, default=RatioConfig.eps_l, help="L* vote margin")
    parser.add_argument("--color-topic", help="color image topic (generic ROS bags)")
    parser.add_argument("--depth-topic", help="depth image topic (generic ROS bags)")
    parser.set_defaults(run=run)


def frame_range(text: str) -> tuple[int, int | None]:
    """``A:B`` (either side may be empty) as ``(start, stop)``; argparse reports errors."""
    head, sep, tail = text.partition(":")
    try:
        start = int(head) if head else 0
        stop = int(tail) if tail else None
    except ValueError:
        start, stop = -1, None
    if not sep or start < 0 or (stop is not None and stop <= start):
        msg = f"expected A:B with 0 <= A < B, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return start, stop


def run(args: argparse.Namespace) -> int:
    config = RatioConfig(variant=args.variant, eps_r=args.eps_r, eps_l=args.eps_l)
    with open_recording(
        args.recording, color_topic=args.color_topic, depth_topic=args.depth_topic
    ) as recording:
        total = len(recording)
        start, stop = _clamp(args.frames or (0, None), total, "--frames")
        reference_range = args.reference_frames
        if args.reference is None and reference_range is None:
            reference_range = find_reference_frames(recording.path)
            if reference_range is None:
                msg = (
                    f"{recording.path}: no reference image: give --reference-frames A:B or "
                    "--reference PATH (no truth.json with reference_frames next to it)"
                )
                raise UsageError(msg)
        if reference_range is not None:
            reference_range = _clamp(reference_range, total, "reference frames")
            reference = mean_color(recording.frames(*reference_range))[0]
        else:
            reference = _external_reference(Path(args.reference))
        intr = recording.color_intrinsics
        if reference.shape[:2] != (intr.height, intr.width):
            msg = (
                f"reference is {reference.shape[1]}x{reference.shape[0]}, the recording's "
                f"color is {intr.width}x{intr.height}"
            )
            raise UsageError(msg)
        geometry_range = args.geometry_frames or reference_range or (0, GEOMETRY_FRAMES)
        g_start, g_stop = _clamp(geometry_range, total, "geometry frames")
        g_stop = min(g_stop, g_start + GEOMETRY_FRAMES)
        try:
            depth = average_depth(frame.depth for frame in recording.frames(g_start, g_stop))
            geometry = scene_geometry(depth, intr)
            estimator = RatioEstimator(geometry, reference, config=config)
        except GeometryError as err:
            raise UsageError(f"{recording.path}: {err}") from err
        args.out.mkdir(parents=True, exist_ok=True)
        written = 0
        frames = tqdm(
            recording.frames(start, stop),
            total=stop - start,
            desc="lightest ratio",
            unit="frame",
        )
        for frame in frames:
            ratio_map = estimator(frame.color, dense=args.dense)
            stem = f"ratio_{frame.index:05d}"
            save_npy(args.out / f"{stem}.npy", ratio_map.delta)
            save_png(args.out / f"{stem}.png", ratio_image(ratio_map))
            written += 1
    print(f"wrote {written} ratio maps to {args.out}")
    return 0


def _clamp(span: tuple[int, int | None], total: int, what: str) -> tuple[int, int]:
    """``span`` cut to the recording's ``total`` frames; empty is an error."""
    start, stop = span[0], total if span[1] is None else min(span[1], total)
    if start >= stop:
        shown = f"{span[0]}:{'' if span[1] is None else span[1]}"
        msg = f"{what} {shown} select no frame (the recording has {total})"
        raise UsageError(msg)
    return start, stop


def _external_reference(path: Path) -> npt.NDArray[np.float32]:
    """The reference image of ``--reference``: an image file, or the mean of a recording."""
    if path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES:
        return load_reference_image(path)
    with open_recording(path) as other:
        if len(other) == 0:
            msg = f"{path}: the reference recording has no frames"
            raise UsageError(msg)
        return mean_color(other.frames())[0]
