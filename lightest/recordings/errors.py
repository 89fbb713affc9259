"""The one exception family of the recordings package."""

from __future__ import annotations

from pathlib import Path


class RecordingError(Exception):
    """A recording that cannot be read; the message is one line naming the file."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
