"""Sun direction from attached shadow boundaries (Wehrwein et al., section 5.3).

An attached shadow boundary has normals orthogonal to the sun; the cross product of two
boundary normals is a hypothesis, and inliers are boundary points within ``tolerance_deg``
of orthogonal whose boundary vector points the hypothesis's way and whose normal turns
towards it across the boundary (an attached boundary's does; it also rejects the flipped
hypothesis). Normals are quantized and
each bin counts once, so a flat cast-shadow edge (thousands of equal normals) cannot outvote
a curved attached edge. Each bin counts with the largest weight of its inliers (how well
observed as an attached boundary, :mod:`lightest.sun.boundary`): hypotheses are ranked by
that support, and a frame whose best support is under ``min_support`` reports no direction
rather than one that the few boundary points it has cannot pin down. With a geo-registered
camera, candidates along the day's sun path replace the random hypotheses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.sun.boundary import Boundary

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class DirectionConfig:
    """RANSAC options: ``hypotheses`` pairs drawn, ``tolerance_deg`` from orthogonal,
    ``bin_deg`` the normal quantization step, ``min_support`` the least weighted count of
    inlier bins that gives a direction."""

    hypotheses: int = 400
    tolerance_deg: float = 10.0
    bin_deg: float = 6.0
    seed: int = 0
    #: With the ground's normal known, hypotheses with the sun lower than this above the
    #: ground (degrees) are rejected: the sun of a sunlit frame is never below it.
    min_elevation_deg: float = 2.0
    min_support: float = 2.0


class SunEstimate(NamedTuple):
    """``direction``: (3,) unit vector towards the sun (camera frame) or None; ``inliers``:
    distinct normal bins agreeing; ``inlier_mask``: (M,) over the boundary points; ``choice``:
    index of the chosen sun-path candidate (-1 for RANSAC); ``support``: the bins' weighted
    count."""

    direction: Array | None
    inliers: int
    inlier_mask: npt.NDArray[np.bool_]
    choice: int = -1
    support: float = 0.0


class Support(NamedTuple):
    """Per candidate: ``counts`` (C,) distinct inlier bins, ``support`` (C,) the sum over
    those bins of their inliers' largest weight, ``masks`` (C, M) inliers."""

    counts: npt.NDArray[np.intp]
    support: Array
    masks: npt.NDArray[np.bool_]


def normal_bins(normals: Array, bin_deg: float) -> npt.NDArray[np.intp]:
    """(M,) bin ids of unit normals on a cube grid of about ``bin_deg`` cells."""
    if len(normals) == 0:
        return np.zeros(0, dtype=np.intp)
    cells = np.floor(normals / math.radians(bin_deg)).astype(np.int64)
    _, inverse = np.unique(cells, axis=0, return_inverse=True)
    return inverse.reshape(-1)


def inlier_support(
    candidates: Array, boundary: Boundary, bins: npt.NDArray[np.intp], tolerance_deg: float
) -> Support:
    """The distinct-bin inliers of (C, 3) sun directions and their weighted support."""
    near = np.abs(candidates @ boundary.normals.T) < math.sin(math.radians(tolerance_deg))
    inlier = near & (candidates @ boundary.vectors.T > 0) & (candidates @ boundary.turns.T > 0)
    hit = np.full((len(candidates), int(bins.max(initial=-1)) + 1), -1.0)
    rows, cols = np.nonzero(inlier)
    np.maximum.at(hit, (rows, bins[cols]), boundary.weights[cols])
    return Support((hit >= 0).sum(axis=1), np.maximum(hit, 0.0).sum(axis=1), inlier)


def _refine(direction: Array, normals: Array, weights: Array) -> Array:
    """The direction most orthogonal to the inlier normals (weighted least squares), same
    side; the plain one where no inlier has weight."""
    scale = np.sqrt(weights) if weights.any() else np.ones(len(weights))
    _, _, vt = np.linalg.svd(normals * scale[:, None], full_matrices=False)
    refined = vt[-1]
    return refined if refined @ direction > 0 else -refined


def ransac_direction(
    boundary: Boundary, *, config: DirectionConfig | None = None, up: Array | None = None
) -> SunEstimate:
    """Sun direction by RANSAC over pairs of boundary normals; with ``up`` (the ground's
    unit normal) only hypotheses above the ground count (``min_elevation_deg``)."""
    config = config or DirectionConfig()
    m = len(boundary.index)
    none = SunEstimate(None, 0, np.zeros(m, dtype=bool))
    if m < 2:
        return none
    rng = np.random.default_rng(config.seed)
    pairs = rng.integers(0, m, size=(config.hypotheses, 2))
    cross = np.cross(boundary.normals[pairs[:, 0]], boundary.normals[pairs[:, 1]])
    norm = np.linalg.norm(cross, axis=1)
    keep = norm > math.sin(math.radians(config.tolerance_deg))
    if not keep.any():
        return none
    hypotheses = cross[keep] / norm[keep, None]
    hypotheses = np.concatenate([hypotheses, -hypotheses])
    floor = math.sin(math.radians(config.min_elevation_deg))
    if up is not None:
        hypotheses = hypotheses[hypotheses @ up > floor]
        if len(hypotheses) == 0:
            return none
    bins = normal_bins(boundary.normals, config.bin_deg)
    scored = inlier_support(hypotheses, boundary, bins, config.tolerance_deg)
    best = int(np.argmax(scored.support))
    direction, mask = hypotheses[best], scored.masks[best]
    count, support = int(scored.counts[best]), float(scored.support[best])
    if mask.sum() >= 3:
        refined = _refine(direction, boundary.normals[mask], boundary.weights[mask])
        again = inlier_support(refined[None], boundary, bins, config.tolerance_deg)
        above = up is None or refined @ up > floor
        if above and again.support[0] >= support:
            direction, mask = refined, again.masks[0]
            count, support = int(again.counts[0]), float(again.support[0])
    found = direction if support >= config.min_support else None
    return SunEstimate(found, count, mask, support=support)


def sun_path_direction(
    boundary: Boundary, candidates: Array, *, config: DirectionConfig | None = None
) -> SunEstimate:
    """The best of (C, 3) sun-path directions (camera frame, sun above the horizon).

    Ties in the support (the 10 degree band is wide) go to the candidate whose inlier
    normals are on average most orthogonal to it. The path needs no ``min_support``: it
    admits one direction per minute of the day, not any.
    """
    config = config or DirectionConfig()
    m = len(boundary.index)
    if m == 0 or len(candidates) == 0:
        return SunEstimate(None, 0, np.zeros(m, dtype=bool))
    bins = normal_bins(boundary.normals, config.bin_deg)
    scored = inlier_support(candidates, boundary, bins, config.tolerance_deg)
    top = np.flatnonzero(scored.support == scored.support.max())
    inliers = scored.masks[top]
    residual = np.abs(candidates[top] @ boundary.normals.T)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (residual * inliers).sum(axis=1) / inliers.sum(axis=1)
    choice = int(top[np.argmin(np.nan_to_num(mean, nan=np.inf))])
    return SunEstimate(
        candidates[choice],
        int(scored.counts[choice]),
        scored.masks[choice],
        choice,
        float(scored.support[choice]),
    )
