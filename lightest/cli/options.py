"""Command-line options shared by the commands: the recording and its reference, the
budget, the output paths and the rerun log."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from lightest.atomic import remove_stale, write_atomic
from lightest.cli import UsageError
from lightest.pipeline import open_replay
from lightest.viz.rerun import VIEWER_SCHEMES, RerunError, RerunSink, import_rerun

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator
    from types import TracebackType

    from lightest.pipeline import Replay

#: What the output options' help says about folders that are not there yet.
CREATED = "missing folders are created"

#: The file of a folder output (:class:`OutputFolder`) that says what the run wrote there.
MANIFEST = "manifest.json"

#: What the folder outputs' help says about :data:`MANIFEST`.
MANIFESTED = (
    f'DIR/{MANIFEST} says {{"complete": false}} while a run writes and, written last, '
    '{"command": [...], "complete": true, "files": [the names this run wrote]}'
)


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


def finite_number(
    low: float = -math.inf, high: float = math.inf, *, open_low: bool = False
) -> Callable[[str], float]:
    """An argparse type: a finite number in ``[low, high]`` (``(low, high]`` with
    ``open_low``). NaN would pass any range check made later (every comparison with it is
    false) and reach the arithmetic, as would an infinity."""
    bounds = f"{'(' if open_low else '['}{low:g}, {high:g}]"
    wanted = "a finite number" + ("" if low == -math.inf and high == math.inf else f" in {bounds}")

    def number(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (low <= value <= high) or (open_low and value == low) or math.isinf(value):
            msg = f"expected {wanted}, got {text!r}"
            raise argparse.ArgumentTypeError(msg)
        return value

    return number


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
    if args.reference is not None:
        # The set-up asks is_file() of it, which raises on a name too long.
        with _unusable_on_os_error("--reference", Path(args.reference)):
            Path(args.reference).exists()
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


def stream_name(text: str) -> str:
    """A stream name the zenoh keys take (:func:`lightest.service.stream_keys`); argparse
    reports errors, before a zenoh session sees the keys."""
    from lightest.service import stream_keys

    try:
        stream_keys(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from err
    return text


def zenoh_endpoint(text: str) -> str:
    """An endpoint zenoh parses (``<protocol>/<address>``); argparse reports errors, which
    zenoh would only raise once the set-up is done."""
    import zenoh

    try:
        zenoh.Config().insert_json5("connect/endpoints", json.dumps([text]))
    except zenoh.ZError as err:
        msg = f"expected a zenoh endpoint <protocol>/<address> (tcp/127.0.0.1:7447), got {text!r}"
        raise argparse.ArgumentTypeError(msg) from err
    return text


def add_client_arguments(parser: argparse.ArgumentParser, *, config_example: str) -> None:
    """``--connect ENDPOINT ...`` and ``--config FILE``: how a client of ``lightest serve``
    reaches it (``config_example``: the file of ``lightest certs`` the command would take)."""
    parser.add_argument(
        "--connect",
        metavar="ENDPOINT",
        action="append",
        default=[],
        type=zenoh_endpoint,
        help=(
            "zenoh endpoint to connect to (repeatable; default: tcp/127.0.0.1:7447, where "
            "lightest serve listens by default, or the --config file's endpoints)"
        ),
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        type=Path,
        help=f"zenoh JSON5 config, such as the {config_example} of lightest certs",
    )


def add_exposure_argument(parser: argparse.ArgumentParser) -> None:
    """``--exposure X``: how bright a virtual object is drawn."""
    parser.add_argument(
        "--exposure",
        type=finite_number(0, open_low=True),
        default=1.0,
        metavar="X",
        help="linear value of a white virtual surface under the full light (default: 1)",
    )


def add_rerun_argument(parser: argparse.ArgumentParser) -> None:
    """``--rerun [FILE.rrd | URL]``: the run in the rerun viewer (:mod:`lightest.viz.rerun`)."""
    parser.add_argument(
        "--rerun",
        nargs="?",
        const=RerunSink(),
        type=rerun_sink,
        metavar="FILE.rrd|URL",
        help="log the run for the rerun viewer: the point cloud, plane, occluder mesh and "
        "camera, then per frame the color image with the lights' shadow outlines, the ratio "
        "map, each light with a line to the plane centre, and intensities, ambient and stage "
        "timings as time series, on the recording's timestamps. FILE.rrd: written there, "
        "under a temporary name until the run ends (open it with `rerun FILE.rrd`); "
        "rerun+http://HOST:PORT/proxy: sent to that viewer; alone: to a viewer it spawns. "
        "Each frame's log takes its own time in the frame loop (its ratios are taken again, "
        "its pictures encoded). Needs rerun-sdk (pip install 'lightest[rerun]')",
    )


def rerun_sink(text: str) -> RerunSink:
    """A ``--rerun`` value: a viewer's gRPC URL, or an .rrd file; argparse reports errors."""
    if text.startswith(VIEWER_SCHEMES):
        return RerunSink(url=text)
    if Path(text).suffix != ".rrd":
        msg = f"expected FILE.rrd or a viewer URL rerun+http://HOST:PORT/proxy, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return RerunSink(file=Path(text))


def check_rerun(sink: RerunSink | None) -> None:
    """Before any work: rerun-sdk is installed, a ``--rerun`` file can be written
    (:func:`writable_file`), a viewer to spawn has a display to open on (on Linux). Raises
    :class:`~lightest.cli.UsageError`."""
    if sink is None:
        return
    if sink.file is not None:
        writable_file(sink.file, "--rerun")
    elif sink.url is None and sys.platform == "linux" and not _has_display():
        msg = (
            "--rerun: no display to spawn a viewer on (DISPLAY and WAYLAND_DISPLAY unset): "
            "give --rerun FILE.rrd, or a viewer's URL rerun+http://HOST:PORT/proxy"
        )
        raise UsageError(msg)
    try:
        import_rerun()
    except RerunError as err:
        raise UsageError(f"--rerun: {err}") from err


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def writable_file(path: Path, option: str) -> None:
    """Check, before any work, that a run can write its output file ``path`` (given as
    ``option``): not a folder, in a folder that takes new files or, where folders are missing,
    under one that does (the writer creates them). The stale temporaries of ``path`` that
    killed runs left are removed. Raises :class:`~lightest.cli.UsageError` naming the option,
    the path and the problem."""
    with _unusable_on_os_error(option, path):
        if path.is_dir():
            _unusable(option, path, "is a folder, expected a file")
        _check_writable(path.parent, option, path)
        remove_stale(path.parent, path.name)


def writable_folder(path: Path | None, option: str) -> None:
    """:func:`writable_file` for an output folder (nothing to check when ``path`` is None);
    the stale temporaries inside it are removed."""
    if path is None:
        return
    with _unusable_on_os_error(option, path):
        if path.exists() and not path.is_dir():
            _unusable(option, path, "is a file, expected a folder")
        _check_writable(path, option, path)
        remove_stale(path)


@contextlib.contextmanager
def _unusable_on_os_error(option: str, path: Path) -> Iterator[None]:
    """A path the system refuses to look at (a name too long, a loop of links) is unusable."""
    try:
        yield
    except OSError as err:
        _unusable(option, path, err.strerror or str(err))


def _check_writable(folder: Path, option: str, path: Path) -> None:
    """``folder``, or the nearest folder above it where it is missing, takes new files."""
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir():
        _unusable(option, path, f"{existing} is a file, not a folder")
    try:
        tempfile.TemporaryFile(dir=existing).close()
    except OSError as err:
        _unusable(option, path, f"cannot create files in {existing} ({err.strerror})")


def _unusable(option: str, path: Path, problem: str) -> NoReturn:
    msg = f"{option} {path}: {problem}"
    raise UsageError(msg)


class OutputFolder:
    """A folder a run writes files into, with a :data:`MANIFEST` that tells this run's files
    from an earlier run's, and a finished run from one that was killed or failed.

    Entering writes ``{"command", "complete": false, "files": []}``; a clean exit rewrites it
    with ``"complete": true`` and the sorted names :meth:`file` gave out; an error leaves it
    incomplete. Check the folder with :func:`writable_folder` first.
    """

    def __init__(self, path: Path, command: list[str]) -> None:
        self.path = path
        self.command = command
        self.files: set[str] = set()

    def file(self, name: str) -> Path:
        """The path of ``name`` inside the folder, listed in the manifest."""
        self.files.add(name)
        return self.path / name

    def __enter__(self) -> OutputFolder:
        self.path.mkdir(parents=True, exist_ok=True)
        self._write_manifest(complete=False)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if kind is None:
            self._write_manifest(complete=True)

    def _write_manifest(self, *, complete: bool) -> None:
        manifest = {"command": self.command, "complete": complete, "files": sorted(self.files)}
        text = json.dumps(manifest, indent=1) + "\n"
        write_atomic(self.path / MANIFEST, lambda stream: stream.write(text.encode()))
