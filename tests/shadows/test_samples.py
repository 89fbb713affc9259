"""The layout of plane samples on their grid: edge bands, signed distances, interiors."""

from __future__ import annotations

import numpy as np

from lightest.shadows.samples import interior, signed_distance


def test_signed_distance_of_a_disc_matches_its_radius() -> None:
    # A disc of radius 10 samples on a 41 x 41 grid with a hole (off the mask) far from it:
    # each sample's distance to the disc's edge is |p - c| - 10, up to the half sample by
    # which a sampled edge lies off the true circle (and the 0.5 of the edge's own offset).
    mask = np.ones((41, 41), dtype=bool)
    mask[0:4, 0:4] = False
    rows, cols = np.nonzero(mask)
    radius = np.hypot(rows - 20, cols - 20)
    disc = radius <= 10
    distance = signed_distance(mask, disc)
    assert (distance[disc] < 0).all() and (distance[~disc] > 0).all()
    np.testing.assert_allclose(distance, radius - 10, atol=1.0)
    # Next to the edge, +-0.5 exactly along a row through the centre.
    row = (rows == 20) & (np.abs(cols - 20) <= 11)
    assert sorted(np.abs(distance[row]))[:4] == [0.5, 0.5, 0.5, 0.5]


def test_signed_distance_within_a_reach_is_near_the_exact_one_and_clipped_past_it() -> None:
    # Within the reach, the 5 x 5 chamfer mask's distances: its steps (1, 1.4, 2.1969)
    # are within 2 % of the Euclidean lengths of the moves they stand for, so a distance
    # of at most 8 samples is off by at most 0.16 (and the +-0.5 of the edge is exact).
    rng = np.random.default_rng(4)
    mask = np.ones((60, 80), dtype=bool)
    mask[:5, :7] = False
    rows, cols = np.nonzero(mask)
    blob = np.hypot((rows - 30) / 12, (cols - 38) / 20) + 0.1 * rng.standard_normal(len(rows)) <= 1
    exact, near = signed_distance(mask, blob), signed_distance(mask, blob, reach=7)
    within = np.abs(exact) <= 7
    np.testing.assert_allclose(near[within], exact[within], atol=0.02 * 8)
    np.testing.assert_array_equal(np.abs(near[np.abs(exact) >= 8.2]), 8.0)
    assert (np.sign(near) == np.sign(exact)).all()


def test_interior_keeps_samples_away_from_the_border() -> None:
    mask = np.zeros((9, 12), dtype=bool)
    mask[1:8, 2:11] = True
    kept = interior(mask, 2).reshape(-1)
    rows, cols = np.nonzero(mask)
    expected = (rows >= 3) & (rows <= 5) & (cols >= 4) & (cols <= 8)
    np.testing.assert_array_equal(kept, expected)
