"""Shadow classification by the ratio maps of synthetic recordings against their truth."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.geometry import average_depth, scene_geometry
from lightest.ratio import RatioConfig, RatioEstimator, mean_color
from lightest.recordings import DepthRegistration
from lightest.synth import PRESETS, Renderer, generate_scene

#: A pixel counts as shadowed below this (linear) illumination ratio.
SHADOW_BELOW = 0.7


@pytest.fixture(scope="module", params=[(0, 0.25), (1, 0.8)], ids=["jitter0.25", "jitter0.8"])
def recording(request):
    """320x240 frames of a default scene; ``exposure_jitter`` 0.8 swings exposure about 2x."""
    seed, jitter = request.param
    scene = generate_scene(PRESETS["default"].replace(scale=0.5, exposure_jitter=jitter), seed)
    renderer = Renderer(scene)
    frames = list(renderer.frames())
    register = DepthRegistration(
        scene.depth, scene.color, scene.depth_to_color, depth_units=scene.depth_units
    )
    start, stop = scene.reference_frames
    geometry = scene_geometry(
        average_depth(register(f.depth) for f in frames[start:stop]), scene.color
    )
    return geometry, frames, (start, stop), renderer.labels == 0


def test_shadow_classification_matches_truth(recording) -> None:
    geometry, frames, (start, stop), truth_plane = recording
    reference, _ = mean_color(frames[start:stop])
    estimator = RatioEstimator(geometry, reference, config=RatioConfig())
    correct, covered = [], []
    for frame in frames[stop:]:
        delta = estimator(frame.color).delta
        known = truth_plane & np.isfinite(delta)
        correct.append(((delta < SHADOW_BELOW) == frame.shadow)[known].mean())
        covered.append(known.sum() / truth_plane.sum())
    assert np.mean(correct) >= 0.95 and np.min(correct) >= 0.93
    assert np.min(covered) >= 0.9
