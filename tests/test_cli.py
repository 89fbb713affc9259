"""The command line as a user meets it: help, and bad input as one line with exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def _lightest(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "lightest", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_subcommands() -> None:
    result = _lightest("--help")
    assert result.returncode == 0
    assert "info" in result.stdout


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda tmp: tmp / "missing.bag", "no such file or directory"),
        (lambda tmp: _write(tmp / "notes.bag", b"hello, not a bag"), "not a recording"),
        (lambda tmp: _write(tmp / "empty.db3", b""), "not a recording"),
        (lambda tmp: _write(tmp / "trunc.bag", b"#ROSBAG V2.0\n\x04\x00"), "bag"),
        (lambda tmp: (tmp / "folder").mkdir() or tmp / "folder", "folder is not a recording"),
    ],
)
def test_bad_recording_is_one_line_exit_2(tmp_path: Path, make, problem: str) -> None:
    path = make(tmp_path)
    before = path.read_bytes() if path.is_file() else None
    result = _lightest("info", str(path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(path) in lines[0]
    assert problem in lines[0]
    assert "Traceback" not in result.stderr
    if before is not None:
        assert path.read_bytes() == before


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path
