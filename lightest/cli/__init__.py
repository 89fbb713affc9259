"""The ``lightest`` command line: one module per subcommand, errors as one line and exit 2."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from lightest.geometry.errors import GeometryError
from lightest.pipeline.setup import SetupError
from lightest.recordings.errors import RecordingError

#: Subcommand modules; each has ``add_parser(subparsers)`` and ``run(args) -> int``.
COMMANDS = ("info", "synth", "ratio", "estimate", "serve", "render", "composite", "bench", "sun")


class UsageError(Exception):
    """Bad input the user can fix; printed as one line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.run(args) or 0)
    except (RecordingError, UsageError, SetupError, GeometryError) as err:
        print(f"lightest {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
