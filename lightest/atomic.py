"""Atomic outputs: write under a temporary sibling, then rename onto the target.

A reader never sees a half-written recording, picture, cache file or line file, and a failed
write leaves the old one intact.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator
    from typing import BinaryIO, TextIO


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A path with ``path``'s name, nothing there yet, inside a temporary sibling folder.

    Write the file or folder there; on a clean exit it replaces ``path``, on an error it is
    removed and ``path`` is untouched. Keeping the name matters to writers that name the
    files inside a folder after it (rosbag2) and readers that pick a format by suffix.
    """
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        tmp = staging / path.name
        yield tmp
        _replace(tmp, path, staging)
    finally:
        shutil.rmtree(staging)


def write_atomic(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """``write`` into a temporary sibling file of ``path``, then rename it onto ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as stream:
            write(stream)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_lines(path: Path) -> Iterator[TextIO]:
    """A text file written line by line into a temporary sibling, renamed onto ``path`` at
    the end; an interrupted run keeps what it wrote in the sibling, never a torn target."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    with os.fdopen(fd, "w", encoding="utf-8") as stream:
        yield stream
    os.replace(tmp, path)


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
