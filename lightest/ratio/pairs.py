"""Partner tables, built once per recording because the reference image is static.

Column ``i`` of a table lists up to K partners of plane sample ``i`` (indices into the same
samples); unused slots hold ``i`` itself, which never passes a vote test, so per-frame voting
is one vectorized pass over a (K, N) array with no ragged lists. The (K, N) layout makes
the per-pixel sums contiguous row additions, several times faster than (N, K) row sums.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from scipy.spatial import cKDTree

if TYPE_CHECKING:
    import numpy.typing as npt

ScalarT = TypeVar("ScalarT", bound=np.generic)

#: Rows sampled at once: bounds the (rows, candidates, 9) temporaries to a few tens of MB.
_CHUNK = 4096


@dataclass(frozen=True)
class PairTable:
    """``partners``: (K, M) sample indices; ``counts``: (M,) int32 real partners per sample.

    ``owners``: (M,) the samples the columns belong to, for a table of some of the N samples
    (:meth:`subset`); None when column ``i`` is sample ``i`` (M = N).
    """

    partners: npt.NDArray[np.intp]
    counts: npt.NDArray[np.int32]
    owners: npt.NDArray[np.intp] | None = None

    @property
    def matched(self) -> npt.NDArray[np.bool_]:
        return self.counts > 0

    def own(self, values: npt.NDArray[ScalarT]) -> npt.NDArray[ScalarT]:
        """The (M, ...) values of the columns' own samples, of (N, ...) ``values``."""
        return values if self.owners is None else values[self.owners]

    def subset(self, samples: npt.NDArray[np.intp]) -> PairTable:
        """The columns of ``samples`` alone, still partnered with all N samples: voting on
        them costs a fraction of the whole table's. All columns in order are the table
        itself, not a copy of it."""
        samples = np.asarray(samples, dtype=np.intp)
        if np.array_equal(samples, np.arange(self.partners.shape[1])):
            return self
        owners = samples if self.owners is None else self.owners[samples]
        return PairTable(
            np.ascontiguousarray(self.partners[:, samples]), self.counts[samples], owners
        )


def albedo_pairs(
    lab: npt.NDArray[np.float32],
    *,
    eps_r: float = 2.5,
    k: int = 16,
    oversample: int = 8,
    rng: np.random.Generator | int | None = 0,
) -> PairTable:
    """Up to ``k`` random partners within CIELAB distance ``eps_r`` for each of (N, 3) colors.

    A plain radius search is O(N^2) on a uniform plane (every pixel matches every other), so
    candidates are drawn uniformly from the 27 Lab cells (of side ``eps_r``) around each
    color and kept if truly within ``eps_r``. Rows whose ``k * oversample`` draws all miss get
    an exact nearest-neighbour search, so "no partner" means none exists. Partners are drawn
    with replacement: a color with few matches repeats them.
    """
    rng = np.random.default_rng(rng)
    lab = np.asarray(lab, dtype=np.float32)
    n = len(lab)
    partners = np.repeat(np.arange(n, dtype=np.int32)[:, None], k, axis=1)
    counts = np.zeros(n, dtype=np.int32)
    if n < 2:
        return PairTable(np.ascontiguousarray(partners.T, dtype=np.intp), counts)
    cell = np.floor(lab / eps_r).astype(np.int64)
    cell -= cell.min(axis=0) - 1
    dims = cell.max(axis=0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    # Cells differing only in the last coordinate are contiguous in key order: the 27
    # neighbour cells are 9 runs [key - 1, key + 1] of the sorted samples.
    da, db = np.meshgrid([-1, 0, 1], [-1, 0, 1], indexing="ij")
    runs = ((cell[:, 0, None] + da.ravel()) * dims[1] + cell[:, 1, None] + db.ravel()) * dims[
        2
    ] + cell[:, 2, None]
    start = np.searchsorted(sorted_key, runs - 1, side="left")
    size = np.searchsorted(sorted_key, runs + 1, side="right") - start
    cumulative = np.cumsum(size, axis=1)
    eps2 = np.float32(eps_r * eps_r)
    # Two rounds: cheap for most rows, more draws only for rows whose cells are crowded with
    # colors outside the ball.
    for draws in (2 * k, oversample * k):
        short = np.flatnonzero(counts < k)
        for lo in range(0, short.size, _CHUNK):
            rows = short[lo : lo + _CHUNK]
            cum = cumulative[rows]
            pick = (rng.random((len(rows), draws)) * cum[:, -1:]).astype(np.int64)
            run = (cum[:, None, :] <= pick[:, :, None]).sum(axis=2)
            first = np.take_along_axis(cum - size[rows], run, axis=1)
            candidates = order[np.take_along_axis(start[rows], run, axis=1) + pick - first]
            diff = lab[candidates] - lab[rows, None, :]
            ok = np.einsum("ijk,ijk->ij", diff, diff) <= eps2
            ok &= candidates != rows[:, None]
            slot = np.cumsum(ok, axis=1) - 1 + counts[rows, None]
            keep = ok & (slot < k)
            r, c = np.nonzero(keep)
            partners[rows[r], slot[r, c]] = candidates[r, c]
            counts[rows] += keep.sum(axis=1, dtype=np.int32)
    _exact_fallback(lab, partners, counts, eps_r=eps_r)
    return PairTable(np.ascontiguousarray(partners.T, dtype=np.intp), counts)


def _exact_fallback(
    lab: npt.NDArray[np.float32],
    partners: npt.NDArray[np.int32],
    counts: npt.NDArray[np.int32],
    *,
    eps_r: float,
) -> None:
    """Nearest-neighbour partners, in place, for rows whose random draws found none.

    Those rows have rare colors, so their neighbourhoods are small and the search cheap.
    """
    missing = np.flatnonzero(counts == 0)
    if missing.size == 0:
        return
    k = partners.shape[1]
    tree = cKDTree(lab)
    _, found = tree.query(lab[missing], k=k + 1, distance_upper_bound=eps_r)
    found = found.reshape(len(missing), k + 1)
    ok = (found < len(lab)) & (found != missing[:, None])
    slot = np.cumsum(ok, axis=1) - 1
    keep = ok & (slot < k)
    r, c = np.nonzero(keep)
    partners[missing[r], slot[r, c]] = found[r, c]
    counts[missing] = keep.sum(axis=1)


def random_partners(n: int, *, k: int = 16, rng: np.random.Generator | int | None = 0) -> PairTable:
    """``k`` uniformly random partners (never the sample itself) for each of ``n`` samples."""
    rng = np.random.default_rng(rng)
    if n < 2:
        return PairTable(np.zeros((k, n), dtype=np.intp), np.zeros(n, dtype=np.int32))
    partners = rng.integers(0, n - 1, size=(k, n), dtype=np.intp)
    partners += partners >= np.arange(n)
    return PairTable(partners, np.full(n, k, dtype=np.int32))
