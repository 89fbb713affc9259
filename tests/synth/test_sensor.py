"""The R200-like depth sensor: noise growing as z², and holes where no depth is valid."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.synth import SceneConfig
from lightest.synth.sensor import DepthSensor

#: 0.1 mm units: quantization adds 0.03 mm of noise, far below the millimetres checked.
UNITS = 1e-4
#: No random holes, blobs or flying pixels: only the noise and the static holes remain.
CLEAN = SceneConfig(depth_noise=0.003, depth_dropout=0.0, depth_blobs=0.0, flying_pixels=0.0)


def _sensor(z: np.ndarray, config: SceneConfig, **masks: np.ndarray) -> DepthSensor:
    cos_incidence = masks.get("cos_incidence", np.ones_like(z))
    stereo_hidden = masks.get("stereo_hidden", np.zeros(z.shape, dtype=bool))
    return DepthSensor(z, cos_incidence, stereo_hidden, config, units=UNITS)


@pytest.mark.parametrize("z", [0.5, 1.0, 2.0, 3.5])
def test_noise_sigma_is_depth_noise_times_z_squared(z: float) -> None:
    truth = np.full((200, 200), z)
    raw = _sensor(truth, CLEAN)(np.random.default_rng(0))
    error = raw * UNITS - truth
    # 40 000 samples: the standard deviation is known to about 0.4 %, the mean to 0.5 % sigma.
    sigma = CLEAN.depth_noise * z**2
    assert error.std() == pytest.approx(sigma, rel=0.02)
    assert abs(error.mean()) < 0.02 * sigma


def test_holes_where_depth_is_invalid_and_nowhere_else() -> None:
    z = np.full((4, 5), 1.5)
    z[0, 0] = 0.0  # no surface
    z[0, 1] = 0.3  # nearer than the 0.4 m minimum
    z[0, 2] = 4.5  # farther than the 4 m maximum
    cos_incidence = np.ones_like(z)
    cos_incidence[1, 0] = np.cos(np.radians(80.0))  # beyond the 78 degree grazing limit
    stereo_hidden = np.zeros(z.shape, dtype=bool)
    stereo_hidden[2, 0] = True
    sensor = _sensor(z, CLEAN, cos_incidence=cos_incidence, stereo_hidden=stereo_hidden)
    expected = np.zeros(z.shape, dtype=bool)
    expected[0, :3] = expected[1, 0] = expected[2, 0] = True
    for seed in range(5):
        raw = sensor(np.random.default_rng(seed))
        assert raw.dtype == np.uint16
        np.testing.assert_array_equal(raw == 0, expected)


def test_dropout_makes_that_share_of_holes() -> None:
    config = CLEAN.replace(depth_dropout=0.1)
    raw = _sensor(np.full((200, 200), 1.0), config)(np.random.default_rng(1))
    assert np.mean(raw == 0) == pytest.approx(0.1, abs=0.005)
