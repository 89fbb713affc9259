"""Outdoor stacks end to end: one pass for the static part, then labels and sun per frame,
then the sun across the stack (:meth:`SunEstimator.estimate_stack`): one day's path through
the frames' directions, which keeps a frame with little attached shadow from wandering."""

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
    SunEstimate,
    inlier_support,
    normal_bins,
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
from lightest.sun.track import fit_day_circle, ground_up, settle_day_circle

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Mapping

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics, RGBDFrame
    from lightest.sun.boundary import Boundary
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
    """One frame's result: (N,) ``score`` and ``labels``, the boundary, the paper's RANSAC
    estimate, the sun-path estimate (None without a path) and its Unix time (None likewise),
    RANSAC with the sun above the ground (``grounded``) and the stack's day path at the
    frame (``steady``, from :meth:`SunEstimator.estimate_stack` only)."""

    score: npt.NDArray[np.float32]
    labels: npt.NDArray[np.int8]
    boundary: Boundary
    ransac: SunEstimate
    path: SunEstimate | None
    time: float | None
    grounded: SunEstimate | None = None
    steady: SunEstimate | None = None

    @property
    def constrained(self) -> SunEstimate:
        """The RANSAC estimate under the most priors this result has: on the day's path,
        else above the ground (whose direction is None where only suns below it fit)."""
        if self.steady is not None and self.steady.direction is not None:
            return self.steady
        return self.ransac if self.grounded is None else self.grounded

    @property
    def best(self) -> SunEstimate:
        if self.path is not None and self.path.direction is not None:
            return self.path
        return self.constrained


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
        #: The ground's normal, camera frame: the sun is above it.
        self.up = path.enu[:, 2] if path is not None else ground_up(points)

    def estimate(self, luminance: npt.NDArray[np.float32]) -> FrameSun:
        """Labels and sun direction of one frame from its (N,) point luminances."""
        score = self.labeler.scores(luminance)
        labels = self.labeler.labels(score)
        with np.errstate(invalid="ignore", divide="ignore"):
            shading = luminance / self.labeler.mean
        boundary = self.boundaries.find(labels, shading)
        ransac = ransac_direction(boundary, config=self.config.direction)
        grounded = ransac_direction(boundary, config=self.config.direction, up=self.up)
        path, time = None, None
        if self._candidates is not None:
            directions, times = self._candidates
            path = sun_path_direction(boundary, directions, config=self.config.direction)
            time = float(times[path.choice]) if path.direction is not None else None
        return FrameSun(score, labels, boundary, ransac, path, time, grounded)

    def estimate_stack(
        self, luminances: npt.NDArray[np.float32], timestamps: Array | list[float]
    ) -> list[FrameSun]:
        """Every frame of (F, N) ``luminances`` at ``timestamps`` (s, the recording's clock,
        any offset from UTC), then the sun as one day's motion: the day circle through the
        grounded directions, settled where the frames' boundaries support it best, gives
        each frame's ``steady`` one; with a sun path, one clock offset for all frames picks
        each frame's sun-path candidate."""
        stamps = np.asarray(timestamps, dtype=np.float64)
        results = [self.estimate(row) for row in luminances]
        found = [
            (i, r.grounded.direction, r.grounded.support)
            for i, r in enumerate(results)
            if r.grounded is not None and r.grounded.direction is not None
        ]
        circle = None
        if found:
            index, directions, support = zip(*found, strict=True)
            circle = fit_day_circle(
                np.array(directions), stamps[list(index)], up=self.up, weights=np.array(support)
            )
        if circle is not None:
            circle = settle_day_circle(circle, stamps, self._evidence(results))
            on_circle = circle.at(stamps)
            results = [
                r._replace(steady=self._scored(r.boundary, d))
                for r, d in zip(results, on_circle, strict=True)
            ]
        if self._candidates is not None:
            results = self._joint_path(results, stamps)
        return results

    def _evidence(self, results: list[FrameSun]) -> Callable[[Array], Array]:
        """The score of (K, F, 3) paths through the frames of ``results``: over the frames
        whose RANSAC found support, each one's support at the path relative to that (at
        most 1), none for a direction below the ground. Summed so, a frame's evidence
        counts whether or not it sufficed for a direction of its own."""
        config = self.config.direction
        frames = [
            (i, r.boundary, normal_bins(r.boundary.normals, config.bin_deg), r.ransac.support)
            for i, r in enumerate(results)
            if r.ransac.support > 0
        ]

        def score(paths: Array) -> Array:
            total = np.zeros(len(paths))
            for i, boundary, bins, best in frames:
                directions = paths[:, i]
                support = inlier_support(directions, boundary, bins, config.tolerance_deg)
                above = directions @ self.up > 0
                total += np.where(above, np.minimum(support.support / best, 1.0), 0.0)
            return total

        return score

    def _scored(self, boundary: Boundary, direction: Array) -> SunEstimate:
        """``direction`` as an estimate of ``boundary``: its distinct-bin inliers."""
        bins = normal_bins(boundary.normals, self.config.direction.bin_deg)
        scored = inlier_support(
            direction[None], boundary, bins, self.config.direction.tolerance_deg
        )
        return SunEstimate(
            direction, int(scored.counts[0]), scored.masks[0], support=float(scored.support[0])
        )

    def _joint_path(self, results: list[FrameSun], stamps: Array) -> list[FrameSun]:
        """One clock offset for the whole stack: the sun-path index of frame 0 whose shifts
        by the frames' clock differences collect the most support (each frame's relative to
        its best); of equal ones the middle."""
        assert self.path is not None and self._candidates is not None
        directions, times = self._candidates
        shift = np.rint((stamps - stamps[0]) / self.path.step_s).astype(np.intp)
        config = self.config.direction
        c = len(directions)
        score = np.zeros(c)
        for result, k in zip(results, shift, strict=True):
            if len(result.boundary.index) == 0:
                continue
            bins = normal_bins(result.boundary.normals, config.bin_deg)
            support = inlier_support(
                directions, result.boundary, bins, config.tolerance_deg
            ).support
            if support.max() == 0:
                continue
            # A frame k steps after frame 0 takes candidate c0 + k; past the day, nothing.
            valid = np.arange(c) + k
            inside = (valid >= 0) & (valid < c)
            score[inside] += support[valid[inside]] / support.max()
        top = np.flatnonzero(score == score.max())
        first = int(top[len(top) // 2])
        out = []
        for result, k in zip(results, shift, strict=True):
            index = first + int(k)
            if not 0 <= index < c:
                out.append(result)
                continue
            estimate = self._scored(result.boundary, directions[index])
            out.append(
                result._replace(path=estimate._replace(choice=index), time=float(times[index]))
            )
        return out
