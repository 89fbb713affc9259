"""Atomic outputs: write under a temporary sibling, then rename onto the target.

A reader never sees a half-written recording, picture, cache file or line file, and a failed
or interrupted write leaves the old one intact and no temporary behind. The temporaries are
named ``.NAME.PID.XXXXXXXX.partial`` (PID the writer's process id), so that only a killed
run's ones (its process gone) are recognised as stale and removed: :func:`remove_stale`.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator
    from typing import BinaryIO, TextIO

#: What :mod:`tempfile` puts between a temporary's prefix and suffix.
_RANDOM = "[a-z0-9_]{8}"
_SUFFIX = ".partial"


def _prefix(path: Path) -> str:
    """The start of the name of a temporary sibling of ``path`` this process writes."""
    return f".{path.name}.{os.getpid()}."


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A path with ``path``'s name, nothing there yet, inside a temporary sibling folder.

    Write the file or folder there; on a clean exit it replaces ``path``, on an error it is
    removed and ``path`` is untouched. Keeping the name matters to writers that name the
    files inside a folder after it (rosbag2) and readers that pick a format by suffix.
    Missing folders above ``path`` are created.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(_SUFFIX, _prefix(path), path.parent))
    try:
        tmp = staging / path.name
        yield tmp
        _replace(tmp, path, staging)
    finally:
        shutil.rmtree(staging)


def write_atomic(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """``write`` into a temporary sibling file of ``path``, then rename it onto ``path``."""
    fd, tmp = tempfile.mkstemp(_SUFFIX, _prefix(path), path.parent)
    try:
        with os.fdopen(fd, "wb") as stream:
            write(stream)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_lines(path: Path) -> Iterator[TextIO]:
    """A text file written line by line into a temporary sibling (what is flushed can be
    followed there), renamed onto ``path`` at the end; on an error or an interrupt the
    sibling is removed and ``path`` is untouched. Missing folders above it are created."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(_SUFFIX, _prefix(path), path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as stream:
            yield stream
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def remove_stale(folder: Path, name: str | None = None) -> list[Path]:
    """Remove the temporaries in ``folder`` of output ``name`` (default: of any output)
    whose writing process is gone (a ``kill -9``, a power cut); returns those removed.

    Other files, and the temporaries of runs still going, are left alone.
    """
    stem = ".+" if name is None else re.escape(name)
    pattern = re.compile(rf"\.{stem}\.(\d+)\.{_RANDOM}{re.escape(_SUFFIX)}")
    removed = []
    for entry in folder.iterdir() if folder.is_dir() else ():
        match = pattern.fullmatch(entry.name)
        if match is None or _running(int(match.group(1))):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process, or not a pid: leave it
    return True


def _replace(tmp: Path, path: Path, staging: Path) -> None:
    if not (tmp.is_dir() and path.is_dir()):
        os.replace(tmp, path)
        return
    # A folder cannot be renamed onto a non-empty one: move the old one aside first.
    old = staging / f"{path.name}.old"
    os.replace(path, old)
    try:
        os.replace(tmp, path)
    except OSError:
        os.replace(old, path)
        raise
