"""Plane samples pooled into blocks: the ratio votes' samples merged into the light solver's
working samples, and those into its search level's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt


@dataclass(frozen=True)
class BlockPooling:
    """Samples of a mask merged ``factor`` x ``factor`` at a time: the light solver's cost is
    linear in its samples, and shadows of lights metres away need no finer grid than the
    ratio votes do.

    ``mask``: (h // factor, w // factor) blocks whose pixels are all in the fine mask;
    ``members``: (n, factor²) fine sample index of each block's pixels.
    """

    mask: npt.NDArray[np.bool_]
    members: npt.NDArray[np.intp]

    def mean(self, values: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        """Per block, the mean of its members' finite ``values`` (N,) or (N, C); NaN if none."""
        values = np.asarray(values, dtype=np.float32)
        if self.members.shape[1] == 1:  # factor 1: every sample is its own block, in order
            return values
        return finite_mean(values[self.members])

    def mean_of_maps(self, maps: npt.NDArray[np.generic]) -> npt.NDArray[np.float32]:
        """Per map and block, the mean of the block's members in the (C, N) ``maps``, all
        finite (a bank of visibility maps): (C, n), where :meth:`mean` would gather
        sample-major."""
        count, size = self.members.shape
        members = np.take(maps, self.members.ravel(), axis=1).reshape(len(maps), count, size)
        return members.mean(axis=2, dtype=np.float32)

    def then(self, coarser: BlockPooling) -> BlockPooling:
        """These blocks merged again by ``coarser`` (a pooling of this one's ``mask``), as one
        pooling of the fine samples."""
        members = self.members[coarser.members].reshape(len(coarser.members), -1)
        return BlockPooling(coarser.mask, members)


def finite_mean(blocks: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Mean over axis 1 of the finite values of (n, m) or (n, m, C) ``blocks``; NaN if none."""
    blocks = np.asarray(blocks, dtype=np.float32)
    if blocks.shape[1] == 1:
        return blocks[:, 0]
    known = np.isfinite(blocks)
    count = known.sum(axis=1)
    total = np.where(known, blocks, np.float32(0.0)).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(count > 0, total / count, np.float32(np.nan)).astype(np.float32)


def block_pooling(mask: npt.NDArray[np.bool_], factor: int) -> BlockPooling:
    """Blocks of ``factor`` x ``factor`` pixels of ``mask`` (H, W) that lie wholly in it,
    with the indices of their pixels among ``mask``'s True pixels in row-major order."""
    if factor < 1:
        msg = f"factor must be a positive integer, got {factor}"
        raise ValueError(msg)
    h, w = mask.shape[0] // factor, mask.shape[1] // factor
    index = np.full(mask.shape, -1, dtype=np.intp)
    index[mask] = np.arange(int(mask.sum()))
    tiles = index[: h * factor, : w * factor].reshape(h, factor, w, factor).transpose(0, 2, 1, 3)
    blocks = tiles.reshape(h, w, factor * factor)
    coarse = np.all(blocks >= 0, axis=2)
    return BlockPooling(mask=coarse, members=blocks[coarse])
