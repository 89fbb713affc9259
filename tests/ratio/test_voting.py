"""Vote rules on hand-built tables with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.ratio import PairTable, ratio_of_ratios_votes
from lightest.ratio.voting import brighter_partner_votes, exposure_gain


def full_table(n: int) -> PairTable:
    """Every sample partners every other one (K = n - 1)."""
    partners = np.array([[j for j in range(n) if j != i] for i in range(n)]).T
    return PairTable(partners.astype(np.intp), np.full(n, n - 1, dtype=np.int32))


def test_paper_votes_known_ratios() -> None:
    lightness = np.array([30.0, 60.0, 62.0, 58.0, 20.0], np.float32)
    table = full_table(5)
    delta = brighter_partner_votes(lightness, lightness + 10, table, min_vote_fraction=0.25)
    # Sample 0 (30) is voted by 60, 62, 58: ratio 30 / 60; 4 (20) by those and 30: 20 / 52.5.
    assert delta[0] == pytest.approx(0.5)
    assert delta[4] == pytest.approx(20 / 52.5)
    np.testing.assert_array_equal(delta[1:4], [1.0, 1.0, 1.0])  # no brighter partner: lit


def test_low_votes_mean_lit_and_no_partner_means_nan() -> None:
    value = np.array([10.0, 50.0, 50.0, 50.0, 50.0], np.float32)
    table = full_table(5)
    table = PairTable(table.partners, np.array([4, 4, 4, 4, 0], dtype=np.int32))
    delta = brighter_partner_votes(value, value + 5, table, min_vote_fraction=0.25)
    assert delta[0] == pytest.approx(0.2)
    assert np.isnan(delta[4])
    # Sample 0 has only one voter of four: below a 50 % vote fraction it counts as lit.
    one_voter = np.array([10.0, 50.0, 5.0, 5.0, 5.0], np.float32)
    strict = brighter_partner_votes(one_voter, one_voter + 5, full_table(5), min_vote_fraction=0.5)
    assert strict[0] == 1.0


def test_ratio_of_ratios_cancels_exposure() -> None:
    rng = np.random.default_rng(0)
    lit = rng.uniform(0.9, 1.1, 80)
    shading = np.concatenate([lit, 0.2 * lit[:20]]).astype(np.float32)
    table = full_table(100)
    delta, score = ratio_of_ratios_votes(shading, table, threshold=3.0, confidence=0.25)
    assert (delta[:80] == 1.0).all() and (score[:80] == 1.0).all()
    assert (score[80:] == 0.0).all()
    np.testing.assert_allclose(delta[80:], 0.2 * lit[:20] / lit.mean(), rtol=0.05)
    scaled, scaled_score = ratio_of_ratios_votes(7.5 * shading, table)
    np.testing.assert_allclose(scaled, delta, rtol=1e-5)
    np.testing.assert_array_equal(scaled_score, score)


def test_ratio_of_ratios_leaves_ambiguous_pixels_unlabeled() -> None:
    # Sample 0 is brighter than half its partners by > T and darker than the other half.
    shading = np.array([1.0] + [4.0] * 4 + [0.2] * 4, np.float32)
    delta, score = ratio_of_ratios_votes(shading, full_table(9), threshold=3.0, confidence=0.25)
    assert score[0] == pytest.approx(0.5)
    assert np.isnan(delta[0])


def test_exposure_gain_is_the_median_ratio() -> None:
    reference = np.linspace(0.1, 0.9, 101, dtype=np.float32)
    frame = 1.7 * reference
    frame[:30] *= 0.3  # shadowed minority
    assert exposure_gain(frame, reference) == pytest.approx(1.7, rel=1e-5)
    assert exposure_gain(frame, np.zeros_like(reference)) == 1.0
