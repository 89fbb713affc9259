"""The plain-text table of ``lightest bench``."""

from __future__ import annotations

from lightest.bench import format_table
from lightest.bench.table import BenchRow


def test_small_values_keep_two_significant_digits() -> None:
    rows = [
        BenchRow("lights", "jitter", 0.0055, "m", 0.01, False),
        BenchRow("lights", "jitter", 0.012, "m", 0.01, False),
        BenchRow("lights", "p99", 916.914, "ms", 33.0, False),
        BenchRow("lights", "refine", 0.0, "ms"),
    ]
    lines = format_table(rows).splitlines()
    assert lines[0].split() == ["suite", "case", "value", "unit", "target"]
    assert [line.split()[2:] for line in lines[2:]] == [
        ["0.0055", "m", "<=", "0.01", "ok"],
        ["0.012", "m", "<=", "0.01", "MISSED"],
        ["916.91", "ms", "<=", "33", "MISSED"],
        ["0.00", "ms"],
    ]
