"""Benchmarks behind ``lightest bench``: speed and memory figures as a printed table.

Targets are checked here, not by timed tests; each suite returns rows of
:class:`BenchRow` that the CLI prints.
"""

from __future__ import annotations

from lightest.bench.table import BenchRow, format_table

__all__ = ["BenchRow", "format_table"]
