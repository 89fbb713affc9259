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


def test_interior_keeps_samples_away_from_the_border() -> None:
    mask = np.zeros((9, 12), dtype=bool)
    mask[1:8, 2:11] = True
    kept = interior(mask, 2).reshape(-1)
    rows, cols = np.nonzero(mask)
    expected = (rows >= 3) & (rows <= 5) & (cols >= 4) & (cols <= 8)
    np.testing.assert_array_equal(kept, expected)
