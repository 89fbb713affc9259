"""Command-line options shared by the commands that read a recording and its reference."""

from __future__ import annotations

import argparse
import contextlib
from typing import TYPE_CHECKING

from lightest.pipeline import open_replay

if TYPE_CHECKING:
    from lightest.pipeline import Replay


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


def add_recording_arguments(parser: argparse.ArgumentParser, *, topics: bool = True) -> None:
    """RECORDING, its near-ambient reference (frames or a path), ``--frames`` and, with
    ``topics``, the color and depth topics of generic ROS bags."""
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
    parser.add_argument("--frames", metavar="A:B", type=frame_range, help="frames to process")
    if topics:
        parser.add_argument("--color-topic", help="color image topic (generic ROS bags)")
        parser.add_argument("--depth-topic", help="depth image topic (generic ROS bags)")


def positive_count(text: str) -> int:
    """A whole number >= 1 (work units, frames); argparse reports errors."""
    try:
        units = int(text)
    except ValueError:
        units = 0
    if units < 1:
        msg = f"expected a whole number >= 1, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return units


#: What ``--budget`` means where each frame's solution waits for it (``lightest estimate``).
PER_FRAME_BUDGET = (
    "refinement work per frame, in units of about one search round (3 ms on a 2-core CPU "
    "renderer; 6 settled a new light within about 10 frames on the bench): a light that "
    "appears or moves is reported at once and refined over the next frames, so no frame "
    "stalls, at some cost in accuracy; counted, not timed, so runs repeat exactly. Default: "
    "each refinement runs to its end in the frame that needs it (most accurate, slowest frames)"
)


def add_budget_argument(
    parser: argparse.ArgumentParser, *, default: int | None = None, meaning: str = PER_FRAME_BUDGET
) -> None:
    """``--budget UNITS``: the light solver's refinement work per frame it solves."""
    parser.add_argument(
        "--budget", type=positive_count, default=default, metavar="UNITS", help=meaning
    )


def open_replay_of(
    args: argparse.Namespace, *, estimated: bool = True
) -> contextlib.AbstractContextManager[Replay]:
    """:func:`~lightest.pipeline.open_replay` of what :func:`add_recording_arguments` parsed
    (and ``--geometry-frames`` where the command has it)."""
    return open_replay(
        args.recording,
        estimated=estimated,
        frames=args.frames,
        reference_frames=args.reference_frames,
        reference=args.reference,
        geometry_frames=getattr(args, "geometry_frames", None),
        color_topic=getattr(args, "color_topic", None),
        depth_topic=getattr(args, "depth_topic", None),
    )
