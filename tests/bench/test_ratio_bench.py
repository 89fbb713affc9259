"""The ratio suite's metrics, exactly on constructed inputs and on a tiny synth recording."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightest.bench.ratio import (
    TUNED,
    VALIDATION,
    SynthCase,
    exposure_swing,
    measure,
    plane_metrics,
    shadow_separation,
)
from lightest.geometry import Plane
from lightest.ratio import DEFAULT_MAP_VARIANT, MAP_VARIANTS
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


def test_shadow_separation_of_known_values() -> None:
    values = np.array([0.2, 0.5, 0.5, 0.9, 1.0, 1.0], dtype=np.float32)
    shadow = np.array([True, True, False, True, False, False])
    accuracy, auc = shadow_separation(values, shadow)
    assert accuracy == pytest.approx(5 / 6)  # shadow below 1.0: only the lit 0.5 is wrong
    # Of the 9 shadow-lit pairs, 7 have the shadow below and one (0.5, 0.5) is a tie.
    assert auc == pytest.approx(7.5 / 9)
    order = np.argsort(values)
    assert shadow_separation(values[order[::-1]], shadow[order[::-1]]) == (accuracy, auc)
    assert shadow_separation(np.array([0.3, 0.4, 1.0]), np.array([True, True, False])) == (
        1.0,
        1.0,
    )


def test_shadow_separation_without_shadow_or_light() -> None:
    ones = np.ones(4, dtype=np.float32)
    accuracy, auc = shadow_separation(ones, np.zeros(4, dtype=bool))
    assert accuracy == 1.0 and math.isnan(auc)
    assert math.isnan(shadow_separation(ones[:0], np.zeros(0, dtype=bool))[0])


def test_validation_seeds_are_apart_from_the_tuned() -> None:
    assert not {c.seed for c in VALIDATION} & {c.seed for c in TUNED}
    assert {c.lights for c in VALIDATION} == {1, 2, 3}
    assert any(c.light_radius_m for c in VALIDATION) and not all(
        c.light_radius_m for c in VALIDATION
    )
    assert SynthCase(7, 3, 0.5, 0.03).describe() == "seed 7 (3 lights, jitter 0.5, lamps 0-3 cm)"
    # Issue 23: the validation scenes are as varied as the world, up to five occluders.
    assert {c.preset for c in VALIDATION} == {"varied"} and {c.preset for c in TUNED} == {"default"}
    assert max(c.occluders or 0 for c in VALIDATION) == 5
    assert (
        SynthCase(8, 1, 0.25, preset="varied", occluders=5).describe()
        == "seed 8 (varied, 1 light, 5 occluders, jitter 0.25)"
    )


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
    for variant in MAP_VARIANTS:
        scores = m.scores[variant]
        assert len(scores.frame_ms) == len(scores.covered) == frames
        assert min(scores.covered) >= 0.9, variant
        assert 0 <= scores.auc <= 1 and 0.5 <= scores.accuracy <= 1, variant
    # 160x120: coarse shadow edges.
    assert m.scores[DEFAULT_MAP_VARIANT].accuracy >= 0.93
    assert m.scores[DEFAULT_MAP_VARIANT].auc >= 0.95
