"""Outdoor stacks end to end: one pass for the static part, then labels and sun per frame."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, date, datetime
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from lightest.geometry import GEOMETRY_FRAMES, average_depth
from lightest.solar import day_samples, enu_basis, solar_position, sun_vector, unix_time
from lightest.sun.boundary import BoundaryConfig, BoundaryFinder
from lightest.sun.direction import (
    DirectionConfig,
    ransac_direction,
    sun_path_direction,
)
from lightest.sun.labels import (
    LabelConfig,
    ShadowLabeler,
    cell_luminance,
    grid_stride,
    scene_points,
)

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics, RGBDFrame
    from lightest.sun.boundary import Boundary
    from lightest.sun.direction import SunEstimate
    from lightest.sun.labels import ScenePoints

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class SunConfig:
    labels: LabelConfig = field(default_factory=LabelConfig)
    boundary: BoundaryConfig = field(default_factory=BoundaryConfig)
    direction: DirectionConfig = field(default_factory=DirectionConfig)


@dataclass(frozen=True)
class SunPath:
    """The day's sun directions in the camera frame, every ``step_s`` while it is up.

    ``enu``: (3, 3) columns east, north, up in the camera frame (:func:`enu_basis`).
    """

    latitude: float
    longitude: float
    day: date
    enu: Array
    step_s: float = 60.0

    def candidates(self) -> tuple[Array, Array]:
        """(C, 3) unit camera-frame directions and (C,) Unix times, sun above the horizon."""
        day = datetime(self.day.year, self.day.month, self.day.day, tzinfo=UTC)
        jd = day_samples(day, self.longitude, step_s=self.step_s)
        position = solar_position(jd, self.latitude, self.longitude)
        up = position.elevation > 0
        enu = sun_vector(position.elevation[up], position.azimuth[up])
        return enu @ self.enu.T, unix_time(jd[up])

    @classmethod
    def from_vectors(
        cls, latitude: float, longitude: float, day: date, north: Array, up: Array
    ) -> SunPath:
        return cls(latitude, longitude, day, enu_basis(north, up))

    @classmethod
    def from_place(cls, place: Mapping[str, Any]) -> SunPath:
        """From a place record: ``latitude``, ``longitude`` (degrees), ``date`` (ISO),
        ``north`` and ``up`` (camera-frame vectors), as ``outdoor.json`` stores them."""
        return cls.from_vectors(
            float(place["latitude"]),
            float(place["longitude"]),
            date.fromisoformat(place["date"]),
            np.asarray(place["north"], dtype=np.float64),
            np.asarray(place["up"], dtype=np.float64),
        )


class FrameSun(NamedTuple):
    """One frame's result: (N,) ``score`` and ``labels``, the boundary, the RANSAC estimate,
    the sun-path estimate (None without a path) and its Unix time (None likewise)."""

    score: npt.NDArray[np.float32]
    labels: npt.NDArray[np.int8]
    boundary: Boundary
    ransac: SunEstimate
    path: SunEstimate | None
    time: float | None

    @property
    def best(self) -> SunEstimate:
        return (
            self.path
            if self.path is not None and self.path.direction is not None
            else (self.ransac)
        )


class StackPass(NamedTuple):
    """What the one pass over a recording keeps: the points and (F, N) luminances."""

    points: ScenePoints
    luminances: npt.NDArray[np.float32]
    indices: list[int]
    timestamps: list[float]
    depth: npt.NDArray[np.float32]


def stack_pass(
    frames: Iterable[RGBDFrame], intrinsics: Intrinsics, *, config: SunConfig | None = None
) -> StackPass:
    """Read ``frames`` once: cell luminances of each, the median depth of the first
    :data:`~lightest.geometry.GEOMETRY_FRAMES`, and the scene points from that depth."""
    config = config or SunConfig()
    stride = grid_stride(intrinsics.width, intrinsics.height, config.labels.max_samples)
    cells, indices, stamps = [], [], []
    depths: list[npt.NDArray[np.float32]] = []
    for frame in frames:
        cells.append(cell_luminance(frame.color, stride))
        if len(depths) < GEOMETRY_FRAMES:
            depths.append(frame.depth)
        indices.append(frame.index)
        stamps.append(frame.timestamp)
    depth = average_depth(depths)
    points = scene_points(depth, intrinsics, max_samples=config.labels.max_samples)
    luminances = np.asarray(cells, dtype=np.float32)[:, points.index]
    return StackPass(points, luminances, indices, stamps, depth)


class SunEstimator:
    """Static neighbourhoods, partners and albedo proxy; :meth:`estimate` per frame."""

    def __init__(
        self,
        points: ScenePoints,
        luminances: npt.NDArray[np.float32],
        *,
        path: SunPath | None = None,
        config: SunConfig | None = None,
    ) -> None:
        self.config = config = config or SunConfig()
        self.points = points
        self.labeler = ShadowLabeler(luminances, config=config.labels)
        self.boundaries = BoundaryFinder(points, config=config.boundary)
        self.path = path
        self._candidates = path.candidates() if path is not None else None

    def estimate(self, luminance: npt.NDArray[np.float32]) -> FrameSun:
        """Labels and sun direction of one frame from its (N,) point luminances."""
        score = self.labeler.scores(luminance)
        labels = self.labeler.labels(score)
        with np.errstate(invalid="ignore", divide="ignore"):
            shading = luminance / self.labeler.mean
        boundary = self.boundaries.find(labels, shading)
        ransac = ransac_direction(boundary, config=self.config.direction)
        path, time = None, None
        if self._candidates is not None:
            directions, times = self._candidates
            path = sun_path_direction(boundary, directions, config=self.config.direction)
            time = float(times[path.choice]) if path.direction is not None else None
        return FrameSun(score, labels, boundary, ransac, path, time)
