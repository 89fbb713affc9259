"""Outdoor mode: shadow labels and sun direction of a static camera's day (``lightest sun``).

After Wehrwein et al., "Shadow Detection and Sun Direction in Photo Collections": shadow
labels from ratio-of-ratios votes (exposure-robust), boundary points of attached shadows,
RANSAC or a constrained sun path for the sun direction, the time of day it implies, and
dense soft shadow maps from the labels by the matting Laplacian (section 4.1).
"""

from __future__ import annotations

from lightest.sun.estimator import FrameSun, SunEstimator, SunPath, stack_pass
from lightest.sun.labels import SHADOW, SUNLIT, ScenePoints, dense_shadow_map, grid_to_pixels

__all__ = [
    "SHADOW",
    "SUNLIT",
    "FrameSun",
    "ScenePoints",
    "SunEstimator",
    "SunPath",
    "dense_shadow_map",
    "grid_to_pixels",
    "stack_pass",
]
