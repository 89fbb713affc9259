from __future__ import annotations

import numpy as np
import pytest

from lightest.synth import OutdoorConfig, generate_outdoor, varied_outdoor
from lightest.synth.outdoor import GROUNDS, MIN_ELEVATION_DEG


def test_varied_days_cover_both_hemispheres_with_the_sun_up() -> None:
    configs = [varied_outdoor(seed, frames=9) for seed in range(11, 31)]
    assert varied_outdoor(11, frames=9) == configs[0]  # drawn from the seed alone
    latitudes = [c.latitude for c in configs]
    assert min(latitudes) < -20 and max(latitudes) > 20
    assert len({c.day.month for c in configs}) >= 6
    assert {c.ground for c in configs} == set(GROUNDS)
    for seed, config in zip(range(11, 31), configs, strict=True):
        outdoor = generate_outdoor(config, seed)
        assert outdoor.elevation.min() >= MIN_ELEVATION_DEG - 0.5
        # The truth sun is above the ground plane (up is the ENU basis's third column).
        assert (outdoor.sun @ outdoor.enu[:, 2] > 0).all()


def test_clouds_weaken_the_sun_in_some_frames_only() -> None:
    clear = generate_outdoor(OutdoorConfig(frames=20), 4)
    cloudy = generate_outdoor(OutdoorConfig(frames=20, cloudy=0.4), 4)
    sun = np.array([f.lights[0].intensity for f in clear.scene.frames])
    weak = np.array([f.lights[0].intensity for f in cloudy.scene.frames])
    share = weak / sun
    assert 0 < (share < 1).sum() < 20
    assert share[share < 1].min() >= 0.3 - 1e-9
    # Clouds have their own random stream: the rest of the scene is the clear day's.
    for a, b in zip(clear.scene.occluders, cloudy.scene.occluders, strict=True):
        assert np.array_equal(a.position, b.position)
    assert np.array_equal(clear.sun, cloudy.sun)


def test_boxes_and_grounds() -> None:
    outdoor = generate_outdoor(OutdoorConfig(frames=2, boxes=2, ground="asphalt"), 5)
    assert [o.kind for o in outdoor.scene.occluders].count("box") == 2
    assert outdoor.scene.material == GROUNDS["asphalt"]
    with pytest.raises(ValueError, match="unknown ground"):
        OutdoorConfig(ground="sand")
