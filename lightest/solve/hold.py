"""Frames in which nothing changed keep the last frame's lights without a new selection.

Selection is what notices a light that appears, moves or goes out, and in a static scene it
re-chooses the tracked maps every frame at the cost of the whole per-frame search. Any of
those changes moves the ratio map itself, coherently over a patch of the plane: a shadow the
selection could take covers dozens of samples. Noise and isolated outliers (speckle, vote
flips) move a few samples of a block, not most of them. So while no block has most of its
samples moved since the lights were last selected, the lights are held; gradual changes add
up against that anchor until they count. Changes of samples in shadow both then and now do
not count: that is a light dimming or brightening, which the intensities, fitted every frame,
follow. A light that goes out leaves its shadow lit, one that appears shadows lit samples,
and one that moves does both along its shadow's edge. (A new light whose whole shadow falls
in shadows already there goes unnoticed until something else changes.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lightest.stats import robust_sigma

if TYPE_CHECKING:
    import numpy.typing as npt

#: Most shifts the noise level is measured on.
NOISE_SAMPLES = 8192


@dataclass(frozen=True)
class HoldConfig:
    """``change``: least shift of a sample's ratio that counts, raised to ``noise_sigmas``
    times the frame's own noise (the robust spread of all shifts: the suite's is about
    0.017); a block changes when most of its samples do; ``max_changed``: share of the
    blocks that may change (0.0002: none on a 640x480 plane); ``min_known``: samples with a
    ratio in both maps for a block to count. ``enabled``: False selects every frame."""

    change: float = 0.05
    noise_sigmas: float = 3.0
    max_changed: float = 0.0002
    min_known: int = 4
    enabled: bool = True


def unchanged(
    delta: npt.ArrayLike,
    anchor: npt.ArrayLike,
    blocks: npt.NDArray[np.intp] | None = None,
    config: HoldConfig | None = None,
    explained: npt.NDArray[np.bool_] | None = None,
) -> bool:
    """Whether the (N,) ratio map ``delta`` is the (N,) ``anchor`` up to noise: no more
    than ``config.max_changed`` of the blocks (``blocks`` (N,): each sample's block index;
    None: every sample its own) have most of their samples moved by ``config.change``.
    Samples unknown in either map, and moves of the (N,) ``explained`` samples, do not
    count."""
    config = HoldConfig() if config is None else config
    if not config.enabled:
        return False
    difference = np.asarray(delta, dtype=np.float32) - np.asarray(anchor, dtype=np.float32)
    known = np.isfinite(difference)
    shift = np.abs(difference[known])
    if not len(shift):
        return False
    # Most samples did not move: the median shift is the noise's (a subsample is as good).
    noise = robust_sigma(shift[:: max(1, len(shift) // NOISE_SAMPLES)])
    moved = shift > max(config.change, config.noise_sigmas * noise)
    if explained is not None:
        moved &= ~explained[known]
    if blocks is not None:
        members = blocks[known]
        counts = np.bincount(members)
        votes = np.bincount(members, weights=moved, minlength=len(counts))
        counted = counts >= config.min_known
        moved = 2 * votes[counted] > counts[counted]
    return len(moved) > 0 and int(np.count_nonzero(moved)) <= config.max_changed * len(moved)


def sample_blocks(mask: npt.NDArray[np.bool_], size: int = 4) -> npt.NDArray[np.intp]:
    """(N,) block index of each True pixel of the (h, w) ``mask`` (raster order), for
    ``size`` x ``size`` blocks of the grid."""
    rows, cols = np.nonzero(mask)
    return (rows // size) * (-(-mask.shape[1] // size)) + cols // size
