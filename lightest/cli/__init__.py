"""The ``lightest`` command line: one module per subcommand, errors as one line and exit 2;
SIGINT exits 130 and SIGTERM 143, both after the outputs' temporaries are cleaned up."""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import signal
import sys
from typing import TYPE_CHECKING, NoReturn

import cv2
from threadpoolctl import ThreadpoolController

from lightest.geometry import GeometryError
from lightest.pipeline import SetupError
from lightest.recordings import RecordingError
from lightest.viz.rerun import RerunError

if TYPE_CHECKING:
    from types import FrameType

__all__ = ["limit_threads", "main"]

#: Subcommand modules; each has ``add_parser(subparsers)`` and ``run(args) -> int``.
COMMANDS = (
    "info",
    "synth",
    "ratio",
    "estimate",
    "serve",
    "render",
    "composite",
    "web",
    "certs",
    "bench",
    "sun",
)


class UsageError(Exception):
    """Bad input the user can fix; printed as one line, exit code 2."""


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread as SIGINT raises KeyboardInterrupt: the ``finally``
    blocks and context managers on the way out remove the outputs' temporaries."""


def _terminate(signum: int, _frame: FrameType | None) -> None:
    signal.signal(signum, signal.SIG_DFL)  # a second SIGTERM ends the process at once
    raise _Terminated


class _Parser(argparse.ArgumentParser):
    """An argument error as one line with a pointer to ``--help``, not the whole usage."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="lightest",
        description=(
            "Estimate point lights and ambient light from cast shadows in RGB-D recordings "
            "(librealsense .bag/.db3, ROS1/ROS2 bags, TUM and Open3D image folders)."
        ),
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"lightest.cli.{name}").add_parser(sub)
    return parser


def limit_threads() -> None:
    """One OpenBLAS and one OpenCV worker thread, unless the environment already says how many.

    The per-frame path is many small matrix products and image resizes on a few cores that
    also run the frame decoding threads and the llvmpipe rasterizer; OpenBLAS's and OpenCV's
    own worker threads only contend with those (OpenBLAS's spin between calls). Measured on
    the 2-core reference machine, lights suite: OpenBLAS, per-frame median 37 -> 34 ms, p99
    2.3 -> 1.9 s; OpenCV (two of the recordings), ratio stage median 18 -> 16.5 ms, per-frame
    42.5 -> 40.5 ms. The libraries loaded already are limited at run time; the variables are
    set too, for the OpenBLAS copies loaded later and for child processes.
    """
    if "OPENBLAS_NUM_THREADS" not in os.environ:
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
        ThreadpoolController().select(internal_api="openblas").limit(limits=1)
    if "OPENCV_FOR_THREADS_NUM" not in os.environ:
        os.environ["OPENCV_FOR_THREADS_NUM"] = "1"
        cv2.setNumThreads(1)


#: A value of comma-separated numbers (a vector), which argparse takes for an option when
#: it starts with a minus (``--north -0.34,0.70,-0.63``).
_VECTOR = re.compile(r"-[\d.]+(?:,-?[\d.]+)+")


def _vectors_attached(argv: list[str]) -> list[str]:
    """``argv`` with each vector that starts with a minus attached to the option before it
    (``--north=-0.34,0.70,-0.63``), as a user types it either way."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _VECTOR.fullmatch(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    limit_threads()
    parser = build_parser()
    args = parser.parse_args(_vectors_attached(sys.argv[1:] if argv is None else argv))
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    # What a folder output's manifest records (lightest.cli.options.OutputFolder).
    args.command_line = ["lightest", *(sys.argv[1:] if argv is None else argv)]
    # The services (serve, composite) set their own handlers while they run.
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.run(args) or 0)
    except (RecordingError, UsageError, SetupError, GeometryError, RerunError) as err:
        print(f"lightest {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except _Terminated:
        return 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
