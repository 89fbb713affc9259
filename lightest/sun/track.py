"""The sun across a static camera's stack: one day's path instead of a direction per frame.

Seen from anywhere, the sun turns about the celestial pole at 15 degrees per hour of solar
time (its declination drifts under half a degree a day), so a day's directions lie on a
small circle of the sphere, traversed at a known rate; no location is needed, only the
frames' clock differences, and the circle is never far from a great one: the declination
is within the obliquity (23.44 degrees) of the equator. :func:`fit_day_circle` fits that
rotation to per-frame directions with outliers (RANSAC over axes spread on the sphere,
then a robust least-squares), :func:`settle_day_circle` moves it to where a score of the frames' own
evidence is highest, and :func:`ground_up` gives the ground's normal, above which the sun
must be.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    from lightest.sun.labels import ScenePoints

    Array = npt.NDArray[np.float64]

#: The sun's hour angle rate, radians per second (15 degrees per hour).
SUN_RATE = math.radians(15.0) / 3600.0
#: Sine of the largest declination, the obliquity of the ecliptic: |axis . sun| stays below.
MAX_DECLINATION_SIN = math.sin(math.radians(23.44))


class DayCircle(NamedTuple):
    """A day's sun path: ``axis`` (3,) unit rotation axis (the southern celestial pole, so
    the rotation is positive), ``start`` (3,) unit direction at ``time0`` (s), ``inliers``
    (F,) the frames within the fit's tolerance."""

    axis: Array
    start: Array
    time0: float
    inliers: npt.NDArray[np.bool_]

    def at(self, times: npt.ArrayLike) -> Array:
        """(T, 3) unit sun directions at ``times`` (s, the fitted frames' clock)."""
        angles = SUN_RATE * (np.asarray(times, dtype=np.float64) - self.time0)
        return Rotation.from_rotvec(angles[:, None] * self.axis).apply(self.start)


def _unit(v: Array) -> Array:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def sphere_grid(count: int) -> Array:
    """(count, 3) unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    ring = np.sqrt(1.0 - z * z)
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([ring * np.cos(phi), ring * np.sin(phi), z], axis=1)


def _turned(vectors: Array, axes: Array, angles: Array | float) -> Array:
    """``vectors`` turned by ``angles`` (radians) about unit ``axes`` (Rodrigues; vectors and
    axes broadcast over (..., 3), angles over (...))."""
    cos, sin = np.cos(angles)[..., None], np.sin(angles)[..., None]
    along = np.sum(axes * vectors, axis=-1, keepdims=True)
    return vectors * cos + np.cross(axes, vectors) * sin + axes * along * (1.0 - cos)


def fit_day_circle(
    directions: Array,
    times: Array,
    *,
    up: Array | None = None,
    weights: Array | None = None,
    tolerance_deg: float = 12.0,
    axes: int = 600,
    anchors: int = 30,
) -> DayCircle | None:
    """The rotation at :data:`SUN_RATE` that best explains (F, 3) unit ``directions`` at (F,)
    ``times`` (s): RANSAC whose hypotheses are each of ``axes`` axes spread over the sphere
    with the direction of an anchor frame (the ``anchors`` of most weight) on the path, an
    exhaustive search (pairs of frames give an axis that their noise leaves ill-posed over
    an hour or two); paths past the largest declination and, with ``up``, those that take
    a fitted frame below the ground are left out; inliers are within ``tolerance_deg``; a
    path scores the ``weights`` of its inliers, each frame's trust (1 each without); then a
    soft-L1 least-squares over the inliers. None without three frames that agree."""
    times = np.asarray(times, dtype=np.float64)
    f = len(directions)
    if f < 3:
        return None
    weights = np.ones(f) if weights is None else np.asarray(weights, dtype=np.float64)
    tolerance = math.cos(math.radians(tolerance_deg))
    grid = sphere_grid(axes)
    best: tuple[float, float, int, int] | None = None
    for k in np.argsort(-weights, kind="stable")[:anchors]:
        # (A, F): the path of each axis through frame k's direction, at every frame.
        paths = _turned(directions[k], grid[:, None], SUN_RATE * (times - times[k])[None])
        agree = np.einsum("afc,fc->af", paths, directions)
        inside = agree > tolerance
        valid = (np.abs(grid @ directions[k]) <= MAX_DECLINATION_SIN) & (inside.sum(axis=1) >= 3)
        if up is not None:
            valid &= (paths @ up >= 0).all(axis=1)
        if not valid.any():
            continue
        support = np.where(inside, weights, 0.0).sum(axis=1)
        closeness = np.where(inside, agree, 0.0).sum(axis=1)
        a = int(np.flatnonzero(valid)[np.lexsort((closeness[valid], support[valid]))[-1]])
        if best is None or (support[a], closeness[a]) > best[:2]:
            best = (float(support[a]), float(closeness[a]), a, int(k))
    if best is None:
        return None
    a, k = best[2:]
    start = _turned(directions[k], grid[a], SUN_RATE * (times[0] - times[k]))
    circle = DayCircle(grid[a], start, float(times[0]), np.zeros(f, dtype=bool))
    return _refine(circle, directions, times, tolerance_deg, tolerance)


def _refine(
    circle: DayCircle,
    directions: Array,
    times: Array,
    tolerance_deg: float,
    tolerance: float,
    rounds: int = 2,
) -> DayCircle:
    """Least-squares of the axis and start over the inliers (an outlier's pull, even under
    a robust loss, moves the path by degrees), with a steep penalty past the largest
    declination; the inliers are taken again after each of ``rounds``."""
    axis, start = circle.axis, circle.start
    inliers = np.einsum("ij,ij->i", circle.at(times), directions) > tolerance
    scale = 2 * math.sin(math.radians(tolerance_deg) / 2)
    for _ in range(rounds):
        if inliers.sum() < 3:
            break
        x = least_squares(
            _residuals,
            np.concatenate([axis, start]),
            loss="soft_l1",
            f_scale=scale,
            args=(circle.time0, directions[inliers], times[inliers]),
        ).x
        axis, start = _unit(x[:3]), _unit(x[3:])
        path = DayCircle(axis, start, circle.time0, inliers).at(times)
        inliers = np.einsum("ij,ij->i", path, directions) > tolerance
    return DayCircle(axis, start, circle.time0, inliers)


def _residuals(x: Array, time0: float, directions: Array, times: Array) -> Array:
    """Path minus ``directions`` (flat) for axis ``x[:3]`` and start ``x[3:]``, and the
    penalty past the largest declination."""
    axis, start = _unit(x[:3]), _unit(x[3:])
    fitted = DayCircle(axis, start, time0, np.zeros(0, dtype=bool)).at(times)
    past = 10.0 * max(float(abs(axis @ start)) - MAX_DECLINATION_SIN, 0.0)
    return np.append((fitted - directions).ravel(), past)


def settle_day_circle(
    circle: DayCircle,
    times: Array,
    score: Callable[[Array], Array],
    *,
    steps_deg: tuple[float, ...] = (6.0, 3.0, 1.5),
    samples: int = 100,
    seed: int = 0,
) -> DayCircle:
    """``circle`` moved to where ``score`` of its (K, T, 3) directions at (T,) ``times``
    ((K,) values, higher better) is highest: per step of ``steps_deg``, ``samples`` random
    turns of about that size of the axis and, apart, of the start (paths past the largest
    declination left out), the best taken where it beats the current path."""
    rng = np.random.default_rng(seed)
    times = np.asarray(times, dtype=np.float64)
    axis, start = circle.axis[None], circle.start[None]
    best = float(score(_paths(axis, start, circle.time0, times))[0])
    for step in steps_deg:
        spread = math.radians(step) / math.sqrt(3.0)
        turns = rng.normal(scale=spread, size=(2, samples, 3))
        axes = Rotation.from_rotvec(turns[0]).apply(axis[0])
        starts = Rotation.from_rotvec(turns[1]).apply(start[0])
        valid = np.abs(np.einsum("ij,ij->i", axes, starts)) <= MAX_DECLINATION_SIN
        if not valid.any():
            continue
        axes, starts = axes[valid], starts[valid]
        values = score(_paths(axes, starts, circle.time0, times))
        top = int(np.argmax(values))
        if values[top] > best:
            best, axis, start = float(values[top]), axes[top : top + 1], starts[top : top + 1]
    return circle._replace(axis=axis[0], start=start[0])


def _paths(axes: Array, starts: Array, time0: float, times: Array) -> Array:
    """(K, T, 3) directions at ``times`` of the K paths of (K, 3) ``axes`` and ``starts``."""
    angles = SUN_RATE * (times - time0)
    turns = angles[None, :, None] * axes[:, None, :]
    moved = Rotation.from_rotvec(turns.reshape(-1, 3)).apply(np.repeat(starts, len(times), axis=0))
    return moved.reshape(len(axes), len(times), 3)


def ground_up(points: ScenePoints, *, spread_deg: float = 10.0) -> Array:
    """(3,) unit normal of the ground, the dominant surface: the mean of the normals within
    ``spread_deg`` of their componentwise median (normals face the camera, so this is up)."""
    median = _unit(np.median(points.normals, axis=0))
    near = points.normals @ median > math.cos(math.radians(spread_deg))
    return _unit(points.normals[near].mean(axis=0)) if near.any() else median
