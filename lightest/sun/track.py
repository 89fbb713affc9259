"""The sun across a static camera's stack: one day's path instead of a direction per frame.

Seen from anywhere, the sun turns about the celestial pole at 15 degrees per hour of solar
time (its declination drifts under half a degree a day), so a day's directions lie on a
small circle of the sphere, traversed at a known rate; no location is needed, only the
frames' clock differences, and the circle is never far from a great one: the declination
is within the obliquity (23.44 degrees) of the equator. :func:`fit_day_circle` fits that
rotation to per-frame directions with outliers (RANSAC over pairs of frames, then a robust
least-squares), :func:`settle_day_circle` moves it to where a score of the frames' own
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


def _pair_axes(a: Array, b: Array, angle: float, slack: float, samples: int = 720) -> Array:
    """(K, 3) unit axes about which a positive rotation by ``angle`` takes ``a`` to ``b``:
    they lie on the great circle equidistant from both, where the turn equals ``angle``.
    Where noise has put ``a`` and ``b`` farther apart than ``angle`` turns (a path near a
    great circle, the sun of the tropics), the axis whose turn comes closest, if within
    ``slack`` (radians)."""
    normal = _unit(a - b)
    u = _unit(np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0]))
    v = np.cross(normal, u)
    phi = np.linspace(0, 2 * math.pi, samples, endpoint=False)
    axes = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    pa = a - (axes @ a)[:, None] * axes
    pb = b - (axes @ b)[:, None] * axes
    turn = np.arctan2(np.einsum("ij,ij->i", axes, np.cross(pa, pb)), np.einsum("ij,ij->i", pa, pb))
    diff = np.angle(np.exp(1j * (turn - angle)))
    crossing = np.flatnonzero((np.sign(diff) != np.sign(np.roll(diff, -1))) & (np.abs(diff) < 1))
    if len(crossing) == 0:
        closest = int(np.argmin(np.abs(diff)))
        crossing = np.array([closest] if abs(diff[closest]) < slack else [], dtype=np.intp)
    return axes[crossing]


def fit_day_circle(
    directions: Array,
    times: Array,
    *,
    up: Array | None = None,
    weights: Array | None = None,
    tolerance_deg: float = 12.0,
    pairs: int = 120,
    seed: int = 0,
) -> DayCircle | None:
    """The rotation at :data:`SUN_RATE` that best explains (F, 3) unit ``directions`` at (F,)
    ``times`` (s): RANSAC over (up to ``pairs``) pairs of frames at least half an hour apart
    (inliers within ``tolerance_deg``; paths past the largest declination and, with ``up``,
    those that take a fitted frame below the ground are rejected; a path scores the
    ``weights`` of its inliers, each frame's trust, 1 each without), then a soft-L1
    least-squares over the inliers. None without three frames that agree."""
    times = np.asarray(times, dtype=np.float64)
    f = len(directions)
    if f < 3:
        return None
    weights = np.ones(f) if weights is None else np.asarray(weights, dtype=np.float64)
    tolerance = math.cos(math.radians(tolerance_deg))
    time0 = float(times[0])
    first, second = np.triu_indices(f, 1)
    apart = np.abs(times[second] - times[first]) >= 1800
    candidates = np.stack([first[apart], second[apart]], axis=1)
    if len(candidates) > pairs:
        rng = np.random.default_rng(seed)
        candidates = candidates[rng.choice(len(candidates), pairs, replace=False)]
    best: tuple[float, float, DayCircle] | None = None
    for i, j in candidates:
        turn = SUN_RATE * (times[j] - times[i])
        for axis in _pair_axes(directions[i], directions[j], turn, math.radians(tolerance_deg)):
            if abs(axis @ directions[i]) > MAX_DECLINATION_SIN:
                continue
            start = Rotation.from_rotvec(SUN_RATE * (time0 - times[i]) * axis).apply(directions[i])
            circle = DayCircle(axis, start, time0, np.zeros(f, dtype=bool))
            path = circle.at(times)
            if up is not None and (path @ up < 0).any():
                continue
            agree = np.einsum("ij,ij->i", path, directions)
            inside = agree > tolerance
            score = (float(weights[inside].sum()), float(agree[inside].sum()))
            if inside.sum() >= 3 and (best is None or score > best[:2]):
                best = (*score, circle)
    if best is None:
        return None
    return _refine(best[2], directions, times, tolerance_deg, tolerance)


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
