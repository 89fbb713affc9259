"""Static scene geometry, computed once per recording: the main plane and what stands on it.

:func:`scene_geometry` takes a depth registered to the color camera (the median of a few
reference frames) and returns a :class:`SceneGeometry` whose masks index the color image.
"""

from __future__ import annotations

from lightest.geometry.errors import GeometryError
from lightest.geometry.plane import (
    NOISE_COEFFICIENT,
    Plane,
    SceneGeometry,
    plane_axes,
    scene_geometry,
)
from lightest.geometry.points import (
    GEOMETRY_FRAMES,
    average_depth,
    block_mean,
    organized_normals,
    organized_points,
)

__all__ = [
    "GEOMETRY_FRAMES",
    "NOISE_COEFFICIENT",
    "GeometryError",
    "Plane",
    "SceneGeometry",
    "average_depth",
    "block_mean",
    "organized_normals",
    "organized_points",
    "plane_axes",
    "scene_geometry",
]
