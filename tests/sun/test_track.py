from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from lightest.sun.boundary import Boundary
from lightest.sun.direction import DirectionConfig, ransac_direction
from lightest.sun.labels import ScenePoints
from lightest.sun.track import SUN_RATE, DayCircle, fit_day_circle, ground_up, settle_day_circle


def _degrees(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def test_day_circle_is_recovered_through_outliers() -> None:
    rng = np.random.default_rng(3)
    # A sun-like path: the axis 17 degrees of declination from the start (below 23.44).
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    side = np.cross(axis, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    start = math.cos(math.radians(73)) * axis + math.sin(math.radians(73)) * side
    times = 1.7e9 + np.linspace(0, 9 * 3600, 30)
    truth = DayCircle(axis, start, times[0], np.ones(30, dtype=bool)).at(times)
    assert _degrees(truth[:1], truth[-1:])[0] > 90  # 135 degrees of hour angle
    noisy = truth + rng.normal(0, 0.003, truth.shape)
    noisy /= np.linalg.norm(noisy, axis=1, keepdims=True)
    outliers = rng.choice(30, 5, replace=False)
    for k in outliers:
        turn = np.cross(noisy[k], rng.normal(size=3))
        noisy[k] = Rotation.from_rotvec(math.radians(60) * turn / np.linalg.norm(turn)).apply(
            noisy[k]
        )
    circle = fit_day_circle(noisy, times)
    assert circle is not None
    assert _degrees(circle.at(times), truth).max() < 1.0  # measured 0.2
    assert set(np.flatnonzero(~circle.inliers)) == set(outliers)
    # The fitted path turns at the sun's rate about its axis.
    a, b = circle.at(times[:2])
    pa, pb = a - (a @ circle.axis) * circle.axis, b - (b @ circle.axis) * circle.axis
    turn = math.atan2(circle.axis @ np.cross(pa, pb), pa @ pb)
    assert math.isclose(turn, SUN_RATE * (times[1] - times[0]), rel_tol=1e-6)


def test_few_frames_give_no_circle() -> None:
    assert fit_day_circle(np.eye(3)[:2], np.array([0.0, 3600.0])) is None


def _points(normals: np.ndarray) -> ScenePoints:
    n = len(normals)
    index = np.arange(n)
    return ScenePoints(1, (1, n), index, np.zeros((n, 2), int), np.zeros((n, 3)), normals)


def test_ground_up_is_the_dominant_normal() -> None:
    rng = np.random.default_rng(0)
    up = np.array([0.0, -0.8, -0.6])
    ground = up + rng.normal(0, 0.02, (300, 3))
    objects = rng.normal(size=(120, 3))
    normals = np.concatenate([ground, objects])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    assert _degrees(ground_up(_points(normals))[None], up[None])[0] < 1.0


def test_above_ground_prior_rejects_a_sun_below_the_ground() -> None:
    # An attached boundary whose normals are all orthogonal to a sun under the ground (-z):
    # the paper's RANSAC takes that sun; with the ground's normal (+z) it is rejected.
    below = np.array([0.0, 0.6, -0.8])
    basis = np.linalg.svd(below[None])[2][1:]
    angles = np.linspace(0.2, 2.8, 12)
    normals = np.cos(angles)[:, None] * basis[0] + np.sin(angles)[:, None] * basis[1]
    # Boundary vectors and normal turns point the sun's way, as across an attached edge.
    towards = np.tile(below, (12, 1))
    boundary = Boundary(np.arange(12), towards, normals, 0.1 * towards, np.ones(12))
    config = DirectionConfig(bin_deg=2.0)
    paper = ransac_direction(boundary, config=config)
    assert paper.direction is not None and paper.direction @ below > 0.99
    grounded = ransac_direction(boundary, config=config, up=np.array([0.0, 0.0, 1.0]))
    assert grounded.direction is None or grounded.direction[2] > 0
    assert grounded.inliers < paper.inliers


def _circle(axis: np.ndarray, declination_deg: float, times: np.ndarray) -> DayCircle:
    """A sun path about unit ``axis`` with the given declination, starting at ``times[0]``."""
    side = np.cross(axis, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    tilt = math.radians(90 - declination_deg)
    start = math.cos(tilt) * axis + math.sin(tilt) * side
    return DayCircle(axis, start, times[0], np.ones(len(times), dtype=bool))


def test_trusted_frames_outweigh_more_frames_that_agree_on_another_path() -> None:
    times = 1.7e9 + np.linspace(0, 6 * 3600, 10)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    truth = _circle(axis, 17, times).at(times)
    # Six frames on the same path turned 50 degrees away (cast edges taken for the sun).
    wrong = Rotation.from_rotvec([0.0, math.radians(50), 0.0]).apply(truth)
    chosen = np.arange(10) % 5 < 2  # frames 0, 1, 5, 6: the trusted ones
    directions = np.where(chosen[:, None], truth, wrong)
    weights = np.where(chosen, 5.0, 1.0)
    alike = fit_day_circle(directions, times)
    assert alike is not None and _degrees(alike.at(times), wrong).max() < 1.0
    trusted = fit_day_circle(directions, times, weights=weights)
    assert trusted is not None and _degrees(trusted.at(times), truth).max() < 1.0
    assert set(np.flatnonzero(trusted.inliers)) == set(np.flatnonzero(chosen))


def test_a_tropical_path_is_fitted_where_noise_outruns_the_sun() -> None:
    # The sun on the equator turns on a great circle, the farthest a rotation at its rate
    # can take a direction; spread 2 % wider, no pair of frames has an exact axis.
    times = 1.7e9 + np.linspace(0, 8 * 3600, 17)
    axis = np.array([0.0, -0.6, 0.8])
    truth = _circle(axis, 0, times)
    wide = truth._replace(time0=times[0]).at(times[0] + 1.02 * (times - times[0]))
    circle = fit_day_circle(wide, times)
    assert circle is not None
    assert _degrees(circle.at(times), truth.at(times)).max() < 3.0


def test_settling_moves_a_circle_to_the_best_score_and_keeps_a_best_one() -> None:
    times = 1.7e9 + np.linspace(0, 6 * 3600, 13)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    truth = _circle(axis, 17, times)
    want = truth.at(times)

    def score(paths: np.ndarray) -> np.ndarray:
        # Frames agreeing within 2 degrees, as a boundary's inliers would.
        return (np.einsum("ktj,tj->kt", paths, want) > math.cos(math.radians(2))).sum(axis=1)

    off = truth._replace(start=Rotation.from_rotvec([0.0, 0.0, math.radians(5)]).apply(truth.start))
    assert score(off.at(times)[None])[0] < 13
    settled = settle_day_circle(off, times, score)
    assert score(settled.at(times)[None])[0] == 13
    assert _degrees(settled.at(times), want).max() < 2.0
    # Nothing beats a path every frame agrees with: it stays as it was.
    kept = settle_day_circle(truth, times, score)
    assert np.array_equal(kept.axis, truth.axis) and np.array_equal(kept.start, truth.start)


def test_a_low_sun_seen_on_a_short_morning_gives_its_day() -> None:
    # 49 degrees north in October, the sun 14-25 degrees high: five frames over two hours
    # and one in the afternoon, off by what a sparse boundary's RANSAC gives there (one of
    # them 33 degrees, an outlier). Axes through pairs of such frames are often past the
    # largest declination or take a frame below the ground (some draws got no circle from
    # them); 20 draws of the noise.
    lat, dec = math.radians(49), math.radians(-12.6)
    up = np.array([0.0, 0.0, 1.0])
    hours = np.array([-3.4, -2.65, -2.28, -1.9, -1.53, 2.94])
    day = np.linspace(-3.4, 3.3, 19)

    def sun(hour: np.ndarray) -> np.ndarray:
        """East, north, up towards the sun at ``hour`` (solar time from noon)."""
        h = np.radians(15 * hour)
        cos = math.cos(dec)
        north = math.sin(dec) * math.cos(lat) - cos * np.cos(h) * math.sin(lat)
        height = math.sin(dec) * math.sin(lat) + cos * np.cos(h) * math.cos(lat)
        return np.stack([-cos * np.sin(h), north, height], axis=1)

    want = sun(hours)
    errors = np.radians([3.1, 14.2, 10.8, 1.5, 11.1, 33.0])
    medians = []
    for draw in range(20):
        aside = np.cross(want, np.random.default_rng(draw).normal(size=want.shape))
        aside *= (errors / np.linalg.norm(aside, axis=1))[:, None]
        circle = fit_day_circle(Rotation.from_rotvec(aside).apply(want), 3600 * hours, up=up)
        assert circle is not None
        medians.append(np.median(_degrees(circle.at(3600 * day), sun(day))))
    assert np.percentile(medians, 90) < 20.0  # measured 15.6
