"""The ratio suite's metrics, exactly on constructed inputs and on a tiny synth recording."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightest.bench.ratio import (
    exposure_swing,
    measure,
    plane_metrics,
    shadow_scores,
)
from lightest.geometry import Plane
from lightest.ratio import VARIANTS
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A 160x120 folder recording of two lights under a 2x exposure wander."""
    config = PRESETS["default"].replace(scale=0.25, exposure_jitter=0.8, fps=5.0)
    scene = generate_scene(config, 3)
    return write_synth(tmp_path_factory.mktemp("synth"), scene, fmt="folder", progress=False)


def test_plane_metrics_of_a_known_error() -> None:
    truth = np.zeros((4, 6), dtype=bool)
    truth[:, :4] = True
    found = np.zeros_like(truth)
    found[:, 1:] = True  # 3 of the 4 truth columns
    normal = np.array([0.0, -math.sin(0.5), -math.cos(0.5)])
    tilt = math.radians(2.0)
    tilted = np.array([math.sin(tilt), *(math.cos(tilt) * normal[1:])])
    share, angle = plane_metrics(Plane(tilted, 1.0, found, np.zeros(3)), truth, -3 * normal)
    assert share == pytest.approx(0.75)
    assert angle == pytest.approx(2.0, abs=1e-9)


def test_shadow_scores_count_agreement_and_coverage() -> None:
    plane = np.ones((4, 4), dtype=bool)
    plane[0] = False
    shadow = np.zeros_like(plane)
    shadow[1:3, :2] = True
    delta = np.where(shadow, 0.4, 1.0).astype(np.float32)
    delta[3, 3] = 0.2  # a lit pixel called shadowed
    delta[1, 0] = np.nan  # unclassified
    correct, coverage = shadow_scores(delta, shadow, plane, below=0.7)
    assert correct == pytest.approx(10 / 11)
    assert coverage == pytest.approx(11 / 12)
    nothing = np.full_like(delta, np.nan)
    assert math.isnan(shadow_scores(nothing, shadow, plane, below=0.7)[0])


def test_exposure_swing_is_the_widest_factor_either_way() -> None:
    exposures = np.array([1.0, 3.0, 0.5, 1.5, 2.5])  # reference frames 0-1, mean 2
    assert exposure_swing(exposures, (0, 2)) == pytest.approx(4.0)
    assert exposure_swing(exposures[:4], (0, 2)) == pytest.approx(4.0)
    assert exposure_swing(np.array([2.0, 2.0, 3.0]), (0, 2)) == pytest.approx(1.5)


def test_measure_scores_every_frame_against_the_truth(recording) -> None:
    truth = load_truth(recording.parent)
    m = measure(recording)
    frames = len(truth.frames) - truth.reference_frames[1]
    assert m.plane_share >= 0.97 and m.normal_deg < 1.5
    assert m.swing == pytest.approx(
        exposure_swing([f.exposure for f in truth.frames], truth.reference_frames)
    )
    assert m.swing > 1.2
    for variant in VARIANTS:
        assert len(m.frame_ms[variant]) == len(m.correct[variant]) == frames
        assert np.mean(m.correct[variant]) >= 0.9, variant  # 160x120: coarse shadow edges
        assert min(m.covered[variant]) >= 0.9, variant
