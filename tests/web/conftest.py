"""The served recording of tests/service (one light over one box, 6 frames at half size)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pytest
from service.conftest import SHORT

from lightest.synth import generate_scene, write_synth

if TYPE_CHECKING:
    from pathlib import Path


@pytest.fixture(scope="session")
def short_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder holding recording.db3 and truth.json."""
    root = tmp_path_factory.mktemp("web")
    write_synth(root, generate_scene(SHORT, 0), fmt="db3", progress=False)
    return root
