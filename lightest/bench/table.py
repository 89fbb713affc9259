"""Rows and the plain-text table of ``lightest bench``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Sequence


@dataclass(frozen=True)
class BenchRow:
    """One measured figure and the target it is held to (``None``: reported only)."""

    suite: str
    case: str
    value: float
    unit: str
    target: float | None = None
    #: True when larger is better (frames/s), False for times and memory.
    higher_is_better: bool = True

    @property
    def verdict(self) -> str:
        if self.target is None:
            return ""
        met = self.value >= self.target if self.higher_is_better else self.value <= self.target
        return "ok" if met else "MISSED"

    @property
    def target_text(self) -> str:
        if self.target is None:
            return ""
        return f"{'>=' if self.higher_is_better else '<='} {self.target:g}"


def value_text(value: float) -> str:
    """Two decimals, or two significant digits below 0.1: a 5.5 mm jitter against a 1 cm
    target would read 0.01 m."""
    return f"{value:.2g}" if 0 < abs(value) < 0.1 else f"{value:.2f}"


def format_table(rows: Sequence[BenchRow]) -> str:
    header = ("suite", "case", "value", "unit", "target", "")
    body = [(r.suite, r.case, value_text(r.value), r.unit, r.target_text, r.verdict) for r in rows]
    widths = [max(len(str(line[i])) for line in [header, *body]) for i in range(len(header))]
    lines = [
        "  ".join(str(cell).ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip()
        for line in [header, *body]
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
