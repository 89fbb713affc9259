"""A short synthetic recording served by the tests, and its shadow-map cache."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pytest

from lightest.synth import PRESETS, generate_scene, write_synth

if TYPE_CHECKING:
    from pathlib import Path

#: One white light over one box at half resolution: 3 reference frames, then 6 served.
SHORT = PRESETS["easy"].replace(
    scale=0.5, reference_frames=3, static_frames=6, move_frames=0, switch_frames=0, dim_frames=0
)


@pytest.fixture(scope="session")
def short_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder holding recording.db3 and truth.json."""
    root = tmp_path_factory.mktemp("serve")
    write_synth(root, generate_scene(SHORT, 0), fmt="db3", progress=False)
    return root
