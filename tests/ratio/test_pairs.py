"""Similar-albedo partner tables: exact threshold, no self, spread over the plane."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lightest.ratio import random_partners
from lightest.ratio.pairs import albedo_pairs


def real_partners(table) -> tuple[np.ndarray, np.ndarray]:
    slot, sample = np.nonzero(np.arange(table.partners.shape[0])[:, None] < table.counts)
    return sample, table.partners[slot, sample]


def test_partners_are_within_eps_and_never_self() -> None:
    rng = np.random.default_rng(0)
    palette = rng.uniform(10, 90, size=(6, 3))
    lab = (palette[rng.integers(0, 6, 20000)] + rng.normal(0, 0.9, (20000, 3))).astype(np.float32)
    table = albedo_pairs(lab, eps_r=2.5, k=16, rng=1)
    assert table.partners.shape == (16, 20000)
    sample, partner = real_partners(table)
    assert (np.linalg.norm(lab[sample] - lab[partner], axis=1) <= 2.5 + 1e-5).all()
    assert (sample != partner).all()
    # Unused slots point at the sample itself (they never vote).
    unused = np.arange(16)[:, None] >= table.counts
    assert (table.partners[unused] == np.nonzero(unused)[1]).all()
    assert table.counts.mean() > 15.5


def test_unmatched_exactly_when_no_color_is_within_eps() -> None:
    rng = np.random.default_rng(2)
    lab = rng.uniform(0, 100, size=(3000, 3)).astype(np.float32)  # sparse: many lonely colors
    table = albedo_pairs(lab, eps_r=2.5, k=8, rng=3)
    neighbours = cKDTree(lab).query_ball_point(lab, 2.5, return_length=True) - 1
    np.testing.assert_array_equal(table.matched, neighbours > 0)


def test_partners_are_random_not_nearest() -> None:
    # One uniform albedo: every pixel matches all others; partners must spread over them all,
    # or a shadowed pixel would only meet shadowed neighbours and never be voted.
    lab = np.full((10000, 3), 50.0, np.float32)
    table = albedo_pairs(lab, eps_r=2.5, k=16, rng=4)
    sample, partner = real_partners(table)
    assert np.abs(sample - partner).mean() > 2500  # uniform would give about 3333


def test_random_partners_exclude_self() -> None:
    table = random_partners(50, k=200, rng=5)
    assert (table.partners != np.arange(50)).all()
    assert set(np.unique(table.partners)) == set(range(50))
