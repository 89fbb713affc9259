"""Atomic creation of recordings: write under a temporary sibling, then rename onto the target.

A reader never sees a half-written recording, and a failed write leaves the old one intact.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Iterator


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
