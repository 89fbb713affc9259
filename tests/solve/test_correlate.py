"""Pearson correlation from shadow sums over the candidate bank and what is left of a frame."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.solve import ShadowBank
from lightest.solve.correlate import Matching, PixelSet, sequential_correlations


def _corrcoef(maps: np.ndarray, delta: np.ndarray, mask: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.array([np.corrcoef(m[mask], delta[mask])[0, 1] for m in maps])
    return np.nan_to_num(r)  # a map constant over the set has no correlation: 0


#: What float32 sums over ~1800 pixels leave of a coefficient, in whatever order a CPU's BLAS
#: kernel adds them: a sum's rounding error grows as sqrt(n) eps32 ~ 5e-6 of its terms
#: (n eps32 ~ 2e-4 at worst), and the covariance, a difference of two sums, is divided by
#: the deviations (~0.1 here). 1e-6 held on one CPU and failed on another.
FLOAT32_SUMS = 1e-4


@pytest.mark.parametrize("soft", [False, True])
def test_pearson_from_sums_matches_corrcoef(soft: bool) -> None:
    rng = np.random.default_rng(0)
    m, n = 300, 2000
    visibility = (rng.random((m, n)) > rng.uniform(0.05, 0.4, (m, 1))).astype(np.float32)
    if soft:
        visibility = np.clip(visibility + rng.uniform(0, 0.3, (m, n)), 0, 1).astype(np.float32)
    bank = ShadowBank.from_visibility(rng.random((m, 3)), visibility, coarse_size=64)
    delta = rng.random(n).astype(np.float32)
    delta[rng.random(n) < 0.1] = np.nan
    matching = Matching(bank, delta)
    mask = np.isfinite(delta)
    np.testing.assert_allclose(
        matching.rescore(np.arange(m))[0], _corrcoef(visibility, delta, mask), atol=FLOAT32_SUMS
    )
    # The coarse level is the same statistic over every other pixel of the coarse candidates.
    coarse_mask = np.zeros(n, bool)
    coarse_mask[bank.coarse_pixels] = True
    np.testing.assert_allclose(
        matching.coarse_correlations()[0],
        _corrcoef(visibility[bank.coarse], delta, mask & coarse_mask),
        atol=1e-5,
    )
    # Dropping pixels updates both levels to the correlations over what is left.
    dropped = visibility[7] < 0.5
    matching.drop(dropped)
    mask &= ~dropped
    np.testing.assert_allclose(
        matching.rescore(np.arange(m))[0], _corrcoef(visibility, delta, mask), atol=FLOAT32_SUMS
    )
    np.testing.assert_allclose(
        matching.coarse_correlations()[0],
        _corrcoef(visibility[bank.coarse], delta, mask & coarse_mask),
        atol=1e-5,
    )
    np.testing.assert_allclose(
        matching.correlate(visibility[:5])[0],
        _corrcoef(visibility[:5], delta, mask),
        atol=FLOAT32_SUMS,
    )


def test_coarse_correlations_follow_each_frames_known_pixels() -> None:
    # The bank keeps the coarse counts of the last set of known pixels for the next frame;
    # a frame that knows other pixels must get its own.
    rng = np.random.default_rng(1)
    m, n = 200, 1500
    visibility = (rng.random((m, n)) > 0.2).astype(np.float32)
    bank = ShadowBank.from_visibility(rng.random((m, 3)), visibility, coarse_size=64)
    coarse_mask = np.zeros(n, bool)
    coarse_mask[bank.coarse_pixels] = True
    unknown = [rng.random(n) < 0.1, rng.random(n) < 0.3]
    for frame, missing in enumerate([unknown[0], unknown[0], unknown[1], unknown[0]]):
        delta = rng.random(n).astype(np.float32)
        delta[missing] = np.nan
        np.testing.assert_allclose(
            Matching(bank, delta).coarse_correlations()[0],
            _corrcoef(visibility[bank.coarse], delta, ~missing & coarse_mask),
            atol=1e-5,
            err_msg=f"frame {frame}",
        )


def test_sequential_correlations_drop_each_earlier_shadow() -> None:
    rng = np.random.default_rng(2)
    visibility = (rng.random((4, 3000)) > rng.uniform(0.1, 0.4, (4, 1))).astype(np.float32)
    delta = rng.random(3000).astype(np.float32)
    delta[rng.random(3000) < 0.1] = np.nan
    mask, expected = np.isfinite(delta), []
    for map_k in visibility:
        expected.append(_corrcoef(map_k[None], delta, mask)[0])
        mask &= map_k >= 0.5
    np.testing.assert_allclose(sequential_correlations(visibility, delta), expected, atol=1e-5)
    pixels = PixelSet(delta)
    rows, ratios = pixels.drop(visibility[0] < 0.5)
    np.testing.assert_array_equal(rows, np.flatnonzero(np.isfinite(delta) & (visibility[0] < 0.5)))
    np.testing.assert_array_equal(ratios, delta[rows])
    assert pixels.n == np.count_nonzero(np.isfinite(delta) & (visibility[0] >= 0.5))


def test_bad_shapes_raise() -> None:
    with pytest.raises(ValueError, match="does not match"):
        ShadowBank.from_visibility(np.zeros((3, 3)), np.ones((4, 10)))
    bank = ShadowBank.from_visibility(np.eye(3), np.ones((3, 10)))
    with pytest.raises(ValueError, match="expected"):
        Matching(bank, np.ones(11))
