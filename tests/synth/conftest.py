"""Small synthetic scene configurations, so each test renders in well under a second."""

from __future__ import annotations

import pytest

from lightest.synth import SceneConfig


@pytest.fixture
def tiny() -> SceneConfig:
    """Quarter-size cameras and 14 frames: every segment, a few frames each."""
    return SceneConfig(
        scale=0.25,
        reference_frames=2,
        static_frames=2,
        move_frames=4,
        switch_frames=3,
        dim_frames=3,
    )
