"""Atomic outputs: a reader sees the old file or the new one, never a torn one."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pytest

from lightest.atomic import atomic_lines, atomic_path, write_atomic

if TYPE_CHECKING:
    from pathlib import Path
    from typing import BinaryIO


class Interrupted(Exception):
    """Raised by a writer halfway through."""


def test_completed_write_replaces_the_file(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    write_atomic(target, lambda stream: stream.write(b"new"))
    assert target.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]


def test_write_failing_midway_keeps_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def write(stream: BinaryIO) -> None:
        stream.write(b"half")
        raise Interrupted

    with pytest.raises(Interrupted):
        write_atomic(target, write)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]


def test_atomic_path_keeps_the_name_and_replaces_a_folder(tmp_path: Path) -> None:
    target = tmp_path / "recording"
    target.mkdir()
    (target / "stale.txt").write_text("old")
    with atomic_path(target) as tmp:
        assert tmp.name == "recording" and not tmp.exists()
        tmp.mkdir()
        (tmp / "frame.txt").write_text("new")
        assert (target / "stale.txt").exists(), "the old folder stays until the end"
    assert [p.name for p in target.iterdir()] == ["frame.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["recording"]


def test_atomic_path_failing_midway_leaves_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "picture.png"
    target.write_bytes(b"old")
    with pytest.raises(Interrupted), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise Interrupted
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["picture.png"]


def test_flushed_lines_are_visible_before_the_rename(tmp_path: Path) -> None:
    target = tmp_path / "runs" / "lines.jsonl"
    with atomic_lines(target) as stream:
        stream.write("first\n")
        stream.flush()
        (partial,) = target.parent.glob(".lines.jsonl.*.partial")
        assert partial.read_text() == "first\n"
        assert not target.exists()
        stream.write("second\n")
    assert target.read_text() == "first\nsecond\n"
    assert [p.name for p in target.parent.iterdir()] == ["lines.jsonl"]


@pytest.mark.parametrize("interrupt", [Interrupted, KeyboardInterrupt])
def test_interrupted_lines_keep_the_target_and_no_temporary(
    tmp_path: Path, interrupt: type[BaseException]
) -> None:
    target = tmp_path / "lines.jsonl"
    target.write_text("old\n")
    with pytest.raises(interrupt), atomic_lines(target) as stream:
        stream.write("first\n")
        raise interrupt
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["lines.jsonl"]
