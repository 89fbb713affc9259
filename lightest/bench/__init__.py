"""Benchmarks behind ``lightest bench``: speed and memory figures as a printed table.

Targets are checked here, not by timed tests; each suite returns rows of
:class:`~lightest.bench.table.BenchRow` that the CLI prints.
"""

from __future__ import annotations

from lightest.bench.table import format_table

__all__ = ["format_table"]
