"""Block pooling of ratio samples (the solver's coarser grid)."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.pooling import block_pooling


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


def test_blocks_of_blocks_are_one_pooling_and_maps_pool_as_values_do() -> None:
    mask = np.random.default_rng(2).random((12, 16)) > 0.1
    fine = block_pooling(mask, 2)
    coarse = block_pooling(fine.mask, 2)
    values = np.random.default_rng(3).random(int(mask.sum())).astype(np.float32)
    # No member unknown: the mean of the means of equal blocks is the mean of all, up to
    # float32 rounding of sums of 16 terms in [0, 1) (16 x 2^-24 relative, under 1e-5).
    np.testing.assert_allclose(
        fine.then(coarse).mean(values), coarse.mean(fine.mean(values)), rtol=1e-5
    )
    maps = np.random.default_rng(4).random((3, int(mask.sum()))).astype(np.float32)
    pooled = fine.mean_of_maps(maps)
    assert pooled.shape == (3, int(fine.mask.sum()))
    np.testing.assert_allclose(pooled, fine.mean(maps.T).T, rtol=1e-5)


def test_factor_must_be_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        block_pooling(np.ones((4, 4), dtype=bool), 0)
