"""Hostile input to every command and recording format, each run as ``python -m lightest``
in a subprocess (:mod:`lightest.fuzz`): every run copes or refuses in one line with exit 2.

Junk on every topic the compositor subscribes to (camera, plane, lights, frame) is covered by
tests/service/test_compositor.py over real zenoh sessions, not repeated here. ``make fuzz``
runs thousands of variants of the same generator.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import pytest

from lightest.fuzz import (
    COMMANDS,
    FORMATS,
    RECORDING_COMMANDS,
    Variant,
    checksums,
    judge,
    run_variants,
    table,
)

if TYPE_CHECKING:
    from pathlib import Path

#: The suite's seed, and as many variants as run in about three minutes on two cores.
SEED = 24
VARIANTS = 100


def test_every_hostile_variant_copes_or_refuses_in_one_line(tmp_path: Path) -> None:
    start = time.monotonic()
    outcomes = run_variants(SEED, range(VARIANTS), tmp_path, jobs=2)
    report = table(outcomes)
    print(f"\n{report}\n{VARIANTS} variants in {time.monotonic() - start:.0f} s")
    assert all(outcome.behaved for outcome in outcomes), report
    assert {o.variant.command for o in outcomes} == set(COMMANDS), report
    readers = [o.variant for o in outcomes if o.variant.command in RECORDING_COMMANDS]
    assert {v.fmt for v in readers if v.family == "recording"} == set(FORMATS), report
    assert {v.family for v in readers} == {"recording", "argument", "output", "path"}, report


def _variant(folder: Path, outputs: tuple[tuple[str, str], ...] = ()) -> Variant:
    (folder / "in").mkdir()
    (folder / "in" / "recording.db3").write_bytes(b"SQLite format 3\x00")
    argv = ["estimate", str(folder / "in" / "recording.db3"), "--out", f"{folder}/o.jsonl"]
    names = ("--pool", "recording.db3")
    return Variant(
        0, 0, "estimate", "db3", "argument", "--pool 'x'", argv, names, outputs, folder, 1
    )


@pytest.mark.parametrize(
    ("code", "stderr", "verdict", "why"),
    [
        (2, "lightest estimate: error: argument --pool: expected N", "refused", "exit 2"),
        (2, "WARNING lightest.x: skipped\nlightest estimate: error: --pool x", "refused", "exit 2"),
        (2, "lightest estimate: error: bad value", "defect", "names no file or option"),
        (2, "lightest estimate: error: --pool\nand more", "defect", "2 error lines"),
        (2, "usage: lightest\nlightest estimate: error: --pool", "defect", "2 error lines"),
        (1, "lightest estimate: error: --pool", "defect", "exit 1"),
        (-9, "", "defect", "exit -9"),
        (2, "Traceback (most recent call last):\nKeyError: 1", "defect", "traceback"),
        (0, "", "defect", "incomplete"),
    ],
)
def test_the_judge_tells_a_refusal_from_a_defect(
    tmp_path: Path, code: int, stderr: str, verdict: str, why: str
) -> None:
    variant = _variant(tmp_path, outputs=((str(tmp_path / "o.jsonl"), "file"),))
    outcome = judge(variant, code, b"", stderr.encode(), checksums(tmp_path / "in"))
    assert (outcome.verdict, why in outcome.why) == (verdict, True), outcome.why


@pytest.mark.parametrize(
    ("harm", "why"),
    [
        (lambda folder: (folder / "in" / "recording.db3").write_bytes(b"x"), "input changed"),
        (lambda folder: (folder / "in" / "recording.db3").unlink(), "input changed"),
        (lambda folder: (folder / "in" / "recording.db3-wal").write_bytes(b"x"), "input added"),
        (lambda folder: (folder / ".o.jsonl.12.abcd_123.partial").touch(), "temporary left"),
    ],
)
def test_a_run_that_harms_its_input_or_leaves_a_temporary_is_a_defect(
    tmp_path: Path, harm, why: str
) -> None:
    variant = _variant(tmp_path)
    before = checksums(tmp_path / "in")
    harm(tmp_path)
    outcome = judge(variant, 0, b"", b"", before)
    assert outcome.verdict == "defect" and why in outcome.why, outcome.why
