from __future__ import annotations

from typing import TYPE_CHECKING

import pytest

from lightest.synth import OutdoorConfig, generate_outdoor, write_outdoor

if TYPE_CHECKING:
    from pathlib import Path


@pytest.fixture(scope="module")
def outdoor(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small outdoor day (13 frames at half resolution) with its truth."""
    out = tmp_path_factory.mktemp("outdoor")
    write_outdoor(out, generate_outdoor(OutdoorConfig(scale=0.5, frames=13), 1), progress=False)
    return out
