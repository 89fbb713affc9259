"""Pearson correlation of many shadow maps with one illumination ratio map, from shadow sums.

Visibility maps are mostly 1 (lit), so they are stored as sparse *shadow* maps ``s = 1 - o``.
Over a pixel set of ``n`` pixels with ratio sums ``D = Σd`` and ``Q = Σd²``, a map's Pearson
coefficient needs only its shadow sums ``c = Σs``, ``e = Σs·d`` and ``q = Σs²``:

    r = (c·D - n·e) / sqrt((n·q - c²) · (n·Q - D²))

(``q = c`` for binary maps). One sparse product gives ``c`` and ``e`` of every candidate, and
dropping pixels subtracts only those pixels' contributions (a pixel-major copy of the shadows
makes that a row gather), so the greedy selection costs one pass over the shadow entries plus
the entries of the pixels it explains.

That pass runs on a coarse level: a well-spread subset of the candidates (a few hundred) on
every other pixel. The candidates around each coarse winner are then rescored exactly on all
pixels, so the cost per frame hardly grows with the size of the bank.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

if TYPE_CHECKING:
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Visibility below which a pixel counts as in a map's shadow (binary maps: 0).
SHADOW_LEVEL = 0.5


def _gather(matrix: sparse.csr_array, rows: npt.NDArray[np.intp]) -> tuple[np.ndarray, ...]:
    """Entries of ``rows`` of a CSR matrix: (row position in ``rows``, column, value)."""
    picked = matrix[rows]  # scipy's row gather, in C, keeps each row's order
    owner = np.repeat(np.arange(len(rows)), np.diff(picked.indptr))
    return owner, picked.indices, picked.data


def _spread_subset(positions: Array, size: int) -> npt.NDArray[np.intp]:
    """Indices of ``size`` positions spread by farthest-point sampling (all if fewer)."""
    if len(positions) <= size:
        return np.arange(len(positions))
    chosen = [int(np.argmax(np.linalg.norm(positions - positions.mean(axis=0), axis=1)))]
    distance = np.linalg.norm(positions - positions[chosen[0]], axis=1)
    for _ in range(size - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(positions - positions[chosen[-1]], axis=1))
    return np.sort(np.array(chosen))


@dataclass(frozen=True)
class ShadowBank:
    """Candidate lights and their shadow maps on the N working pixels, built once per scene.

    ``positions``: (M, 3) metres. ``by_light``: (M, N) float32 CSR of ``1 - visibility``.
    The global search of every frame runs on a coarse level: ``coarse`` (Mc,) well-spread
    candidates on ``coarse_pixels`` (Nc,) every few pixels, with their shadows
    ``coarse_by_light`` (Mc, Nc) and pixel-major ``coarse_by_pixel`` (Nc, Mc).
    ``binary``: all maps are 0/1. ``neighbours``: (M, K) indices of each candidate's nearest
    candidates, itself first. ``spacing``: median nearest-neighbour distance (m).
    """

    positions: Array
    by_light: sparse.csr_array
    coarse: npt.NDArray[np.intp]
    coarse_pixels: npt.NDArray[np.intp]
    coarse_by_light: sparse.csr_array
    coarse_by_pixel: sparse.csr_array
    binary: bool
    neighbours: npt.NDArray[np.intp]
    spacing: float
    #: The last known-pixel set given to :meth:`coarse_counts`, and its counts.
    _counts: dict[str, np.ndarray] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @classmethod
    def from_visibility(
        cls,
        positions: npt.ArrayLike,
        visibility: npt.ArrayLike,
        *,
        neighbours: int = 24,
        coarse_size: int = 256,
        pixel_stride: int = 2,
    ) -> ShadowBank:
        """Bank of (M, 3) candidate ``positions`` with their (M, N) ``visibility`` (1 = lit).

        ``visibility`` is uint8 (0/1) or float in [0, 1]. ``neighbours``: how many nearest
        candidates (itself included) are rescored around a coarse winner. ``coarse_size``
        candidates on every ``pixel_stride``-th pixel make the global search, whose cost per
        frame therefore does not grow with M or N.
        """
        positions = np.array(positions, dtype=np.float64).reshape(-1, 3)
        visibility = np.asarray(visibility)
        if visibility.ndim != 2 or len(visibility) != len(positions):
            msg = (
                f"visibility of shape {visibility.shape} does not match "
                f"{len(positions)} candidate positions"
            )
            raise ValueError(msg)
        by_light = sparse.csr_array(1.0 - visibility.astype(np.float32))
        by_light.sort_indices()
        coarse = _spread_subset(positions, coarse_size)
        coarse_pixels = np.arange(0, visibility.shape[1], pixel_stride)
        coarse_by_light = by_light[coarse][:, coarse_pixels].tocsr()
        k = min(neighbours, len(positions))
        if len(positions) > 1:
            distances, nearest = cKDTree(positions).query(positions, k=max(k, 2))
            spacing = float(np.median(distances[:, 1]))
            nearest = np.asarray(nearest[:, :k], dtype=np.intp)
        else:
            spacing, nearest = 0.0, np.zeros((len(positions), 1), dtype=np.intp)
        positions.setflags(write=False)
        return cls(
            positions,
            by_light,
            coarse,
            coarse_pixels,
            coarse_by_light,
            coarse_by_light.T.tocsr(),
            bool(np.all(by_light.data == 1.0)),
            nearest,
            spacing,
        )

    def coarse_counts(self, active: npt.NDArray[np.bool_]) -> Array:
        """Shadowed pixels (Mc,) of each coarse candidate among the (Nc,) ``active`` coarse
        pixels, read-only. A static camera's ratio maps know the same pixels frame after
        frame, so the last set's counts are kept and reused while the set is the same."""
        last = self._counts.get("active")
        if last is None or not np.array_equal(last, active):
            counts = (self.coarse_by_light @ active.astype(np.float32)).astype(np.float64)
            counts.setflags(write=False)
            self._counts.update(active=active.copy(), counts=counts)
        return self._counts["counts"]

    @property
    def n_candidates(self) -> int:
        return self.by_light.shape[0]

    @property
    def n_pixels(self) -> int:
        return self.by_light.shape[1]

    def visibility(self, index: int) -> npt.NDArray[np.float32]:
        """Dense (N,) visibility of candidate ``index``."""
        return 1.0 - self.by_light[[index]].toarray()[0]


def pearson(
    c: npt.NDArray[np.floating],
    e: npt.NDArray[np.floating],
    q: npt.NDArray[np.floating],
    n: float,
    d_sum: float,
    d_squares: float,
) -> Array:
    """Pearson coefficients (K,) of maps from their shadow sums (see the module docstring).

    Maps without shadow or without lit pixels in the set, and a constant ratio map, give 0.
    """
    c = np.asarray(c, dtype=np.float64)
    numerator = c * d_sum - n * np.asarray(e, dtype=np.float64)
    spread = (n * np.asarray(q, dtype=np.float64) - c * c) * (n * d_squares - d_sum * d_sum)
    ok = spread > 1e-9 * max(n, 1.0) ** 4
    return np.where(ok, numerator / np.sqrt(np.where(ok, spread, 1.0)), 0.0)


def _dense_shadow_sums(
    visibility: npt.NDArray[np.floating], columns: npt.NDArray[np.float32], sums: RatioSums
) -> tuple[Array, Array, Array]:
    """Shadow sums ``c, e, q`` (K,) of dense (K, N) maps over a pixel set, from one product
    with its (N, 2) ``[active, delta]`` columns (zero off the set; ``s = 1 - o``)."""
    maps = np.asarray(visibility, dtype=np.float32).reshape(-1, len(columns))
    lit = maps @ columns
    c = sums.n - lit[:, 0].astype(np.float64)
    e = sums.d_sum - lit[:, 1].astype(np.float64)
    q = c + (np.square(maps) @ columns[:, 0] - lit[:, 0]).astype(np.float64)
    return c, e, q


def sequential_correlations(visibility: npt.NDArray[np.floating], delta: npt.ArrayLike) -> Array:
    """Pearson coefficients (K,) of dense (K, N) maps with the (N,) ratio, each over the
    known pixels no earlier map shadows: the coefficients the greedy selection gives the
    same maps chosen in this order."""
    pixels = PixelSet(delta)
    out = np.zeros(len(visibility))
    for k, visibility_k in enumerate(visibility):
        out[k] = pixels.correlate(visibility_k[None])[0][0]
        pixels.drop(visibility_k < SHADOW_LEVEL)
    return out


class RatioSums:
    """Ratio sums ``(n, Σd, Σd²)`` of a pixel set: with each map's shadow sums they give its
    Pearson coefficient (:func:`pearson`) without touching the lit pixels again.

    Products of single vectors here and below use einsum, not BLAS: a threaded BLAS call on
    a short vector costs more in thread wake-ups than the arithmetic on a busy machine.
    """

    def __init__(self, delta: npt.NDArray[np.float32], active: npt.NDArray[np.bool_]) -> None:
        d = delta[active].astype(np.float64)
        self.n, self.d_sum, self.d_squares = (
            float(len(d)),
            float(d.sum()),
            float(np.einsum("i,i", d, d)),
        )

    def remove(self, d: npt.NDArray[np.float64]) -> None:
        self.n -= len(d)
        self.d_sum -= float(d.sum())
        self.d_squares -= float(np.einsum("i,i", d, d))

    def pearson(self, c: Array, e: Array, q: Array) -> Array:
        return pearson(c, e, q, self.n, self.d_sum, self.d_squares)


class PixelSet:
    """The known pixels of one ratio map that no chosen map explains yet: exact Pearson
    coefficients of dense maps over them, and the pixels a chosen map shadows dropped.

    ``delta``: (N,) illumination ratio, NaN where unknown; NaN pixels never count.
    """

    def __init__(self, delta: npt.ArrayLike) -> None:
        delta = np.asarray(delta, dtype=np.float32)
        self.active = np.isfinite(delta)
        self.delta = np.where(self.active, delta, np.float32(0.0))
        self.sums = RatioSums(self.delta, self.active)
        # (N, 2) float32 [active, delta] of the dense products, zeroed as pixels leave.
        self._dense_columns = np.stack([self.active.astype(np.float32), self.delta], axis=1)

    @property
    def n(self) -> float:
        """Pixels left in the set."""
        return self.sums.n

    def correlate(self, visibility: npt.NDArray[np.floating]) -> tuple[Array, Array]:
        """Exact Pearson coefficients and shadowed fractions (K,) of dense (K, N) maps."""
        c, e, q = _dense_shadow_sums(visibility, self._dense_columns, self.sums)
        return self.sums.pearson(c, e, q), c / self.sums.n

    def drop(self, pixels: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.intp], Array]:
        """Remove (N,) bool ``pixels`` from the set; the indices that left it and their
        ratios."""
        rows = np.flatnonzero(pixels & self.active)
        d = self.delta[rows].astype(np.float64)
        self.sums.remove(d)
        self.active[rows] = False
        self.delta[rows] = 0.0
        self._dense_columns[rows] = 0.0
        return rows, d


class Matching(PixelSet):
    """A :class:`PixelSet` whose shadow sums are also kept up to date for the bank's coarse
    level, and computed exactly on demand for any of its candidates."""

    def __init__(self, bank: ShadowBank, delta: npt.ArrayLike) -> None:
        delta = np.asarray(delta, dtype=np.float32)
        if delta.shape != (bank.n_pixels,):
            msg = f"ratio map of shape {delta.shape}, expected ({bank.n_pixels},)"
            raise ValueError(msg)
        super().__init__(delta)
        self.bank = bank
        coarse_active = self.active[bank.coarse_pixels]
        coarse_delta = self.delta[bank.coarse_pixels]
        self.coarse_sums = RatioSums(coarse_delta, coarse_active)
        # One product per vector: scipy's single-vector kernel is about twice as fast as its
        # multi-vector one here, for the same sums.
        self.c = bank.coarse_counts(coarse_active)
        self.e = (bank.coarse_by_light @ coarse_delta).astype(np.float64)
        self.q = self.c
        if not bank.binary:
            squares = bank.coarse_by_light.multiply(bank.coarse_by_light)
            self.q = squares @ coarse_active.astype(np.float64)
        # Where each pixel sits on the coarse level (-1 off it).
        self.slot = np.full(bank.n_pixels, -1)
        self.slot[bank.coarse_pixels] = np.arange(len(bank.coarse_pixels))
        # The dense columns as (2, N) float64 rows for exact rescoring, built on first use.
        self._columns: Array | None = None

    def coarse_correlations(self) -> tuple[Array, Array]:
        """Coarse-level Pearson coefficients and shadowed fractions (Mc,) of the set."""
        return self.coarse_sums.pearson(self.c, self.e, self.q), self.c / self.coarse_sums.n

    def rescore(self, candidates: npt.NDArray[np.intp]) -> tuple[Array, Array]:
        """Exact Pearson coefficients and shadowed fractions (K,) of bank ``candidates``."""
        shadows = self.bank.by_light[candidates]
        if self._columns is None:
            self._columns = np.ascontiguousarray(self._dense_columns.T, dtype=np.float64)
        active, delta = self._columns
        # Two single-vector products, as above: the same sums, a third faster.
        c, e = shadows @ active, shadows @ delta
        q = c if self.bank.binary else shadows.multiply(shadows) @ active
        return self.sums.pearson(c, e, q), c / self.sums.n

    def drop(self, pixels: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.intp], Array]:
        """Remove (N,) bool ``pixels`` from the set, updating the coarse level's sums; the
        indices that left it and their ratios."""
        rows, ratios = super().drop(pixels)
        slots = self.slot[rows]
        on_coarse = slots >= 0
        slots, d = slots[on_coarse], ratios[on_coarse]
        self.coarse_sums.remove(d)
        owner, candidates, shadow = _gather(self.bank.coarse_by_pixel, slots)
        m = len(self.c)
        # Each candidate's sums lose the shadow entries of the dropped pixels. In a binary
        # bank they are all 1: counts, and the ratios themselves, are the same sums, cheaper.
        weights = None if self.bank.binary else shadow
        shaded = d[owner] if weights is None else shadow * d[owner]
        self.c = self.c - np.bincount(candidates, weights=weights, minlength=m)
        self.e = self.e - np.bincount(candidates, weights=shaded, minlength=m)
        if weights is None:
            self.q = self.c
        else:
            self.q = self.q - np.bincount(candidates, weights=shadow**2, minlength=m)
        if self._columns is not None:
            self._columns[:, rows] = 0.0
        return rows, ratios
