"""Constrained QP on the simplex and the Tukey IRLS intensities."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import optimize

from lightest.solve.intensities import (
    IntensityConfig,
    simplex_qp,
    solve_channels,
    solve_intensities,
)


def _brute_force(h: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Exact minimiser by enumerating supports (KKT solve on each, keep the best feasible)."""
    n = len(g)
    best, best_value = None, np.inf
    for size in range(1, n + 1):
        for support in itertools.combinations(range(n), size):
            s = list(support)
            kkt = np.zeros((size + 1, size + 1))
            kkt[:size, :size] = h[np.ix_(s, s)]
            kkt[:size, size] = kkt[size, :size] = 1.0
            solution = np.linalg.lstsq(kkt, np.append(g[s], 1.0), rcond=None)[0]
            x = np.zeros(n)
            x[s] = solution[:size]
            if x.min() < -1e-12:
                continue
            value = 0.5 * x @ h @ x - g @ x
            if value < best_value - 1e-12:
                best, best_value = x, value
    return best


def test_qp_interior_solution_is_the_equality_constrained_optimum() -> None:
    h, g = np.eye(3), np.array([0.2, 0.3, 0.5])
    # g already sums to 1: the unconstrained optimum g is feasible.
    np.testing.assert_allclose(simplex_qp(h, g), g, atol=1e-12)


def test_qp_active_lower_bound() -> None:
    # Unconstrained optimum (1.2, -0.2) violates x2 >= 0: the answer is the vertex (1, 0).
    x = simplex_qp(np.eye(2), np.array([1.2, -0.2]))
    np.testing.assert_allclose(x, [1.0, 0.0], atol=1e-12)
    # Projection of (0.7, 0.6, -0.5) onto the simplex: third bound active, (0.55, 0.45, 0).
    x = simplex_qp(np.eye(3), np.array([0.7, 0.6, -0.5]))
    np.testing.assert_allclose(x, [0.55, 0.45, 0.0], atol=1e-12)


@pytest.mark.parametrize("seed", range(40))
def test_qp_matches_support_enumeration(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    m = rng.normal(size=(n + 3, n))
    h = m.T @ m
    g = rng.normal(size=n) * 2
    x = simplex_qp(h, g)
    expected = _brute_force(h, g)
    assert x.min() >= 0 and abs(x.sum() - 1) < 1e-12
    assert 0.5 * x @ h @ x - g @ x <= 0.5 * expected @ h @ expected - g @ expected + 1e-10
    np.testing.assert_allclose(x, expected, atol=1e-8)


def test_qp_singular_hessian_is_feasible() -> None:
    # Two identical columns (two maps with the same shadow): any split is optimal.
    a = np.column_stack(
        [np.ones(10), np.r_[np.zeros(5), np.ones(5)], np.r_[np.zeros(5), np.ones(5)]]
    )
    d = a @ np.array([0.4, 0.3, 0.3])
    x = simplex_qp(a.T @ a, a.T @ d)
    np.testing.assert_allclose(a @ x, d, atol=1e-10)
    assert x.min() >= 0 and abs(x.sum() - 1) < 1e-12


def _maps(rng: np.random.Generator, k: int, n: int = 20000) -> np.ndarray:
    """Binary maps with overlapping 15 % shadows."""
    return (rng.random((k, n)) > 0.15).astype(np.float32)


def test_irls_recovers_intensities_despite_outliers() -> None:
    rng = np.random.default_rng(3)
    maps = _maps(rng, 3)
    truth = np.array([0.25, 0.35, 0.15, 0.25])
    delta = truth[0] + truth[1:] @ maps + rng.normal(0, 0.02, maps.shape[1])
    outliers = rng.random(len(delta)) < 0.1
    delta[outliers] = rng.uniform(0, 2, int(outliers.sum()))
    delta[rng.random(len(delta)) < 0.05] = np.nan
    fit = solve_intensities(list(maps), delta, config=IntensityConfig(max_pixels=None))
    np.testing.assert_allclose(fit.values, truth, atol=0.01)
    assert abs(fit.values.sum() - 1) < 1e-12
    # A regular subsample of a quarter of the pixels fits as well, weighting only those.
    sub = solve_intensities(list(maps), delta, config=IntensityConfig(max_pixels=5000))
    np.testing.assert_allclose(sub.values, truth, atol=0.01)
    assert 4000 < np.count_nonzero(sub.weights) <= 5000
    # Gross outliers end with zero weight, nearly all inliers keep some.
    assert np.mean(fit.weights[outliers & (np.abs(delta - 1) > 0.5)] == 0) > 0.95
    assert np.mean(fit.weights[~outliers & np.isfinite(delta)] > 0) > 0.95
    assert 0.015 < fit.scale < 0.03
    # Plain least squares is visibly biased by the same outliers.
    ls = solve_intensities(list(maps), delta, config=IntensityConfig(iterations=0))
    assert np.abs(ls.values - truth).max() > 2 * np.abs(fit.values - truth).max()


def test_irls_active_bounds() -> None:
    rng = np.random.default_rng(4)
    maps = _maps(rng, 2)
    # Unconstrained, the ambient would be -0.1 and the second light -0.05 (its shadow is
    # brighter): both end exactly at their lower bound, the first light takes everything.
    delta = -0.1 + 1.1 * maps[0] + 0.05 * (1 - maps[1]) + rng.normal(0, 0.01, maps.shape[1])
    fit = solve_intensities(list(maps), delta)
    np.testing.assert_array_equal(fit.values, [0.0, 1.0, 0.0])


def test_no_lights_and_no_pixels() -> None:
    delta = np.full(100, 0.9, np.float32)
    fit = solve_intensities([], delta)
    np.testing.assert_allclose(fit.values, [1.0])
    fit = solve_intensities([np.ones(100)], np.full(100, np.nan))
    np.testing.assert_allclose(fit.values, [1.0, 0.0])
    assert not fit.weights.any()


def test_channels_share_the_grey_weights() -> None:
    rng = np.random.default_rng(5)
    maps = _maps(rng, 2)
    shares = np.array([[0.2, 0.5, 0.3], [0.3, 0.4, 0.3], [0.5, 0.2, 0.3]])
    delta_rgb = shares[:, :1].T + maps.T @ shares[:, 1:].T + rng.normal(0, 0.01, (maps.shape[1], 3))
    grey = solve_intensities(list(maps), delta_rgb.mean(axis=1))
    per_channel = solve_channels(list(maps), delta_rgb, grey.weights)
    np.testing.assert_allclose(per_channel, shares, atol=0.005)


@pytest.mark.parametrize("seed", range(20))
def test_qp_without_the_simplex_is_nonnegative_least_squares(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    a = rng.normal(size=(n + 5, n))
    b = rng.normal(size=n + 5) * 2
    x = simplex_qp(a.T @ a, a.T @ b, simplex=False)
    np.testing.assert_allclose(x, optimize.nnls(a, b)[0], atol=1e-8)


def test_free_scale_absorbs_a_misjudged_lit_level() -> None:
    # The ratio's lit level 4 % too high, as a quadratic lit level can be at the centre.
    rng = np.random.default_rng(6)
    maps = _maps(rng, 3)
    truth = np.array([0.2, 0.45, 0.2, 0.15])
    delta = 1.04 * (truth[0] + truth[1:] @ maps) + rng.normal(0, 0.01, maps.shape[1])
    free = solve_intensities(list(maps), delta)
    np.testing.assert_allclose(free.values, truth, atol=0.01)
    assert abs(free.gain - 1.04) < 0.01
    # Held at 1, the scale error becomes the lit pixels' residual, the robust scale follows
    # it and the shadow pixels that tell ambient from light are cut as outliers.
    fixed = solve_intensities(list(maps), delta, config=IntensityConfig(free_scale=False))
    assert fixed.gain == 1.0
    assert np.abs(fixed.values - truth).max() > 3 * np.abs(free.values - truth).max()
