"""Outdoor mode: shadow labels and sun direction of a static camera's day (``lightest sun``).

After Wehrwein et al., "Shadow Detection and Sun Direction in Photo Collections": shadow
labels from ratio-of-ratios votes (exposure-robust), boundary points of attached shadows,
RANSAC or a constrained sun path for the sun direction, and the time of day it implies.
"""

from __future__ import annotations

from lightest.sun.boundary import Boundary, BoundaryConfig, BoundaryFinder
from lightest.sun.direction import (
    DirectionConfig,
    SunEstimate,
    inlier_counts,
    normal_bins,
    ransac_direction,
    sun_path_direction,
)
from lightest.sun.estimator import (
    FrameSun,
    StackPass,
    SunConfig,
    SunEstimator,
    SunPath,
    stack_pass,
)
from lightest.sun.labels import (
    SHADOW,
    SUNLIT,
    UNLABELED,
    LabelConfig,
    ScenePoints,
    ShadowLabeler,
    cell_luminance,
    dense_shadow_map,
    grid_stride,
    scene_points,
)

__all__ = [
    "SHADOW",
    "SUNLIT",
    "UNLABELED",
    "Boundary",
    "BoundaryConfig",
    "BoundaryFinder",
    "DirectionConfig",
    "FrameSun",
    "LabelConfig",
    "ScenePoints",
    "ShadowLabeler",
    "StackPass",
    "SunConfig",
    "SunEstimate",
    "SunEstimator",
    "SunPath",
    "cell_luminance",
    "dense_shadow_map",
    "grid_stride",
    "inlier_counts",
    "normal_bins",
    "ransac_direction",
    "scene_points",
    "stack_pass",
    "sun_path_direction",
]
