"""Plane detection on photoreal synthetic R200 recordings (registered, noisy, with holes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightest.geometry import average_depth, scene_geometry
from lightest.recordings import DepthRegistration
from lightest.synth import PRESETS, Renderer, generate_scene


@pytest.mark.parametrize("seed", [0, 5])
def test_plane_of_synthetic_recording(seed: int) -> None:
    scene = generate_scene(PRESETS["default"].replace(scale=0.5), seed)
    renderer = Renderer(scene)
    register = DepthRegistration(
        scene.depth, scene.color, scene.depth_to_color, depth_units=scene.depth_units
    )
    start, stop = scene.reference_frames
    depths = [register(f.depth) for f, _ in zip(renderer.frames(), range(stop), strict=False)]
    geometry = scene_geometry(average_depth(depths[start:stop]), scene.color)
    plane = geometry.plane
    truth = renderer.labels == 0
    assert (plane.inliers & truth).sum() / truth.sum() >= 0.98
    normal = np.asarray(scene.plane.normal)
    assert math.degrees(math.acos(min(1.0, abs(float(plane.normal @ normal))))) < 1.0
    assert (plane.inliers & ~truth).sum() <= 0.05 * plane.inliers.sum()
    occluders = renderer.labels > 0
    assert (geometry.occluders & occluders).sum() >= 0.9 * occluders.sum()
