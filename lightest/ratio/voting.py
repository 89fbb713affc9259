"""Per-frame votes over a partner table: O(N K), no per-pixel Python.

Two schemes. Jiddi et al. (eqs. 2-3): a partner of the same reference albedo votes when it
is clearly brighter in the current frame, and the ratio of a pixel to its voters is its
illumination ratio. Wehrwein et al. (section 3-4): ratio-of-ratios ``R(p, q)`` of the
frame-to-reference ratios of any two pixels, in which camera exposure cancels, voting lit
when ``R > T`` and shadowed when ``R < 1 / T``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.ratio.pairs import PairTable


def brighter_partner_votes(
    value: npt.NDArray[np.float32],
    threshold: npt.NDArray[np.float32],
    table: PairTable,
    *,
    min_vote_fraction: float = 0.5,
) -> npt.NDArray[np.float32]:
    """Illumination ratios (M,) float32 by eqs. 2-3 of Jiddi et al.; NaN where unmatched.

    ``value`` (N,) of every sample, ``threshold`` (M,) of the table's columns. A partner
    ``q`` of ``p`` votes when ``value[q] >= threshold[p]`` (the paper: value L*, threshold
    L* + eps_L); the ratio is ``value[p]`` over the voters' mean value. A pixel is shadowed
    when at least ``min_vote_fraction`` of its partners vote; otherwise it is fully lit
    (ratio 1). One gather of (K, M) values per frame.
    """
    partner_value = np.take(value, table.partners)
    votes = partner_value >= threshold
    count = votes.sum(axis=0, dtype=np.int32)
    partner_value *= votes
    total = partner_value.sum(axis=0)
    needed = np.maximum(1, np.ceil(min_vote_fraction * table.counts))
    significant = (count >= needed) & (total > 0)
    delta = np.ones(len(table.counts), dtype=np.float32)
    own = table.own(value)
    delta[significant] = own[significant] * count[significant] / total[significant]
    delta[~table.matched] = np.nan
    return delta


def ratio_of_ratios_votes(
    shading: npt.NDArray[np.float32],
    table: PairTable,
    *,
    threshold: float = 3.0,
    confidence: float = 0.25,
    min_votes: int = 2,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """Illumination ratios and shadow scores (M,) of the table's columns by Wehrwein et
    al.'s voting.

    ``shading``: (N,) frame / reference luminance of each sample (any exposure). A partner
    ``q`` votes ``p`` lit when ``R = s_p / s_q > threshold``, shadowed when ``R < 1 /
    threshold``; the score is ``S = lit / (lit + shadowed)``. Labels need ``|S - 0.5| >
    confidence`` (c0); a shadowed pixel's ratio is ``s_p`` over its lit voters' mean, a lit
    one's is 1; ambiguous pixels are NaN; with fewer than ``min_votes`` informative votes all
    partners are lit alike, and the pixel counts as lit. Returns (delta, score), score NaN
    where no vote was cast.
    """
    t = np.float32(threshold)
    s_q = np.take(shading, table.partners)
    shading = table.own(shading)
    lit = (t * s_q < shading).sum(axis=0, dtype=np.int32)
    shadow_votes = s_q > t * shading
    shadowed = shadow_votes.sum(axis=0, dtype=np.int32)
    informative = lit + shadowed
    s_q *= shadow_votes
    with np.errstate(invalid="ignore", divide="ignore"):
        score = (lit / informative).astype(np.float32)
        lit_level = s_q.sum(axis=0) / shadowed
        delta = np.where(
            score < 0.5 - confidence,
            shading / lit_level,
            np.where(score > 0.5 + confidence, 1.0, np.nan),
        ).astype(np.float32)
    delta[informative < min_votes] = 1.0
    delta[~np.isfinite(shading)] = np.nan
    return delta, score


def exposure_gain(
    frame: npt.NDArray[np.float32], reference: npt.NDArray[np.float32], *, floor: float = 1e-3
) -> float:
    """Robust frame / reference gain: the median luminance ratio over (N,) samples.

    Most of the plane is lit, so the median is the lit level of the frame relative to the
    reference, whatever the auto-exposure did.
    """
    usable = np.flatnonzero(reference > floor)
    if not usable.size:
        return 1.0
    # A regular subsample is as robust and four times cheaper than the full median.
    usable = usable[:: max(1, usable.size // 16384)]
    gain = float(np.median(frame[usable] / reference[usable]))
    return gain if math.isfinite(gain) and gain > 0 else 1.0
