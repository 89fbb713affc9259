"""``lightest bench``: the speed and memory figures the issues set targets for, as a table."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from lightest.bench import format_table

if TYPE_CHECKING:
    import argparse

#: Suites in pipeline order; each module has ``run() -> list[BenchRow]``.
SUITES = ("recordings", "ratio", "lights", "motion", "service", "soak", "composite", "sun")


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "bench",
        help="measure speed and memory against the project's targets",
        description=(
            "Run the benchmarks (reading/decoding/registration per format, and the later "
            "pipeline stages) on this machine and print one table: measured value, target, "
            "and whether it was met. Exit code 0 even when a target is missed."
        ),
    )
    parser.add_argument(
        "--suite", action="append", choices=SUITES, help="run only this suite (repeatable)"
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    rows = []
    for name in args.suite or SUITES:
        rows.extend(importlib.import_module(f"lightest.bench.{name}").run())
    print(format_table(rows))
    return 0
