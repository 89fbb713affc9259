"""Block pooling of plane samples (the solver's coarser grid)."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.shadows import block_pooling
from lightest.shadows.samples import interior, signed_distance


def test_blocks_wholly_in_the_mask_and_their_nan_aware_mean() -> None:
    mask = np.ones((4, 6), dtype=bool)
    mask[0, 5] = False  # the top-right block is not whole
    values = np.arange(mask.sum(), dtype=np.float32)
    values[1] = np.nan  # one member of the top-left block unknown
    pooling = block_pooling(mask, 2)
    np.testing.assert_array_equal(pooling.mask, [[True, True, False], [True, True, True]])
    image = np.full(mask.shape, np.nan, dtype=np.float32)
    image[mask] = values
    expected = [np.nanmean(image[r : r + 2, c : c + 2]) for r, c in np.argwhere(pooling.mask) * 2]
    np.testing.assert_allclose(pooling.mean(values), expected)
    # Channels pool alike; a block with no known member is NaN.
    rgb = np.stack([values, 2 * values, np.full_like(values, np.nan)], axis=1)
    pooled = pooling.mean(rgb)
    np.testing.assert_allclose(pooled[:, 1], 2 * np.asarray(expected))
    assert np.isnan(pooled[:, 2]).all()


def test_factor_one_is_the_identity() -> None:
    mask = np.random.default_rng(0).random((5, 7)) > 0.3
    values = np.random.default_rng(1).random(int(mask.sum()))
    pooling = block_pooling(mask, 1)
    np.testing.assert_array_equal(pooling.mask, mask)
    np.testing.assert_allclose(pooling.mean(values), values.astype(np.float32))


def test_factor_must_be_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        block_pooling(np.ones((4, 4), dtype=bool), 0)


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
