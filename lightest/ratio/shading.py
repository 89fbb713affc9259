"""A frame's ratios and shading on the light solver's working samples (:class:`FrameRatios`).

A sample's shading is its linear value over the near-ambient reference (the albedo
cancels); samples with no partner of their albedo have none. The votes decide which samples
are fully lit; the lit shading varies smoothly over the table (point-light falloff), so a
quadratic fitted to it robustly is the lit level, and shading over that level is the ratio:
soft, free of the falloff, and it keeps the shadows of weak lights that are shallower than
the votes' eps_L step. Six coefficients need few samples, so only every ``level_stride``-th
block is voted on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.color import LUMINANCE_WEIGHTS
from lightest.interfaces import FrameRatios
from lightest.pooling import finite_mean

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.pooling import BlockPooling
    from lightest.ratio.estimator import RatioEstimator


class _Levelled(NamedTuple):
    """A frame's shading before it is scaled to the centre: (N, 3) linear and (N,) its
    luminance, where it is ``known``, a subsample of the ``lit_samples`` (indices) and the
    (N,) lit ``level``."""

    shading_rgb: npt.NDArray[np.float32]
    shading: npt.NDArray[np.float32]
    known: npt.NDArray[np.bool_]
    lit_samples: npt.NDArray[np.intp]
    level: npt.NDArray[np.float32]


@dataclass(frozen=True)
class ShadingConfig:
    """``soft``: the ratio is the shading over the lit level (False: the votes' own ratio,
    on every sample). ``lit_ratio``: a votes' ratio at or above which a sample is fully lit;
    ``min_lit_samples``: fewest of them for a lit level (else the frame has only the votes'
    ratio); ``lit_color_samples``: most lit samples the lit color's median is taken over.
    The level is fitted ``level_iterations`` times, each without the samples more than
    ``level_shadow_log`` (log shading) below the last, on every ``level_stride``-th block.
    """

    soft: bool = True
    lit_ratio: float = 0.97
    min_lit_samples: int = 64
    lit_color_samples: int = 8192
    level_iterations: int = 3
    level_shadow_log: float = 0.06
    level_stride: int = 4


class ShadingSampler:
    """The :class:`FrameRatios` of frames of one scene, on the blocks of ``pooling``.

    ``ratio``: the scene's ratio estimator (votes, reference); ``centre``: the block at the
    plane centre, where the shading is 1 when fully lit (the lights' shares are there).
    """

    def __init__(
        self,
        ratio: RatioEstimator,
        pooling: BlockPooling,
        centre: int,
        config: ShadingConfig | None = None,
    ) -> None:
        self.ratio, self.pooling, self.centre = ratio, pooling, centre
        self.config = config = config or ShadingConfig()
        terms = _quadratic_terms(pooling.mask)
        self._level_terms = terms.astype(np.float32)
        # The soft ratio votes on the lit level's blocks alone; the votes' ratio on all.
        self._fit = np.arange(0, len(pooling.members), config.level_stride if config.soft else 1)
        self._fit_table = ratio.table.subset(pooling.members[self._fit].ravel())
        self._fit_terms = terms[:, self._fit]
        self._fit_normal = self._fit_terms @ self._fit_terms.T
        self._matched = np.isfinite(pooling.mean(np.where(ratio.table.matched, 1.0, np.nan)))

    def __call__(self, color: npt.NDArray[np.uint8]) -> FrameRatios:
        delta, levelled = self._levelled(color)
        if levelled is None:
            return FrameRatios(delta, None, None, np.ones(3, dtype=np.float32))
        shading_rgb, shading, known, lit_samples, level = levelled
        # Channels-major, so each channel's median is one partition of a contiguous row.
        lit_colors = np.ascontiguousarray(np.take(shading_rgb, lit_samples, axis=0).T)
        lit_colors /= level[lit_samples]
        middle = lit_colors.shape[1] // 2
        lit_rgb = np.partition(lit_colors, middle, axis=1)[:, middle].astype(np.float32)
        centre = level[self.centre]
        shading = np.where(known, shading / centre, np.float32(np.nan))
        # Channel by channel: numpy broadcasts a (3,) factor over (N, 3) three times slower.
        for channel, factor in enumerate(1.0 / (centre * np.maximum(lit_rgb, 1e-6))):
            shading_rgb[:, channel] *= factor
        shading_rgb[~known] = np.nan
        return FrameRatios(delta, shading, shading_rgb, lit_rgb)

    def soft_ratio(self, color: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
        """(N,) float32 :attr:`FrameRatios.delta` of one frame alone: what a ratio map
        shows, without the shading and colors the light solver also takes."""
        return self._levelled(color)[0]

    def _levelled(
        self, color: npt.NDArray[np.uint8]
    ) -> tuple[npt.NDArray[np.float32], _Levelled | None]:
        """The frame's (N,) ratio, and what its shading is made of (None without a lit
        level)."""
        config = self.config
        linear = self.ratio.sample_linear(color)
        with np.errstate(divide="ignore", invalid="ignore"):
            shading_rgb = self.pooling.mean(linear / self.ratio.reference_linear)
        shading = shading_rgb @ LUMINANCE_WEIGHTS.astype(np.float32)
        known = self._matched & np.isfinite(shading) & (shading > 0)
        fit = self._fit
        votes = self.ratio.ratios(linear, self._fit_table).reshape(len(fit), -1)
        fit_delta = finite_mean(votes)
        lit = known[fit] & (fit_delta >= config.lit_ratio)
        if lit.sum() < config.min_lit_samples:
            return self.pooling.mean(self.ratio.ratios(linear)), None
        log_shading = np.log(np.where(known[fit], shading[fit], np.float32(1.0)))
        level = np.exp(self._lit_level(log_shading, lit, known[fit], fit_delta))
        if config.soft:
            delta = np.where(known, np.minimum(shading / level, 1.0), np.nan).astype(np.float32)
        else:
            delta = fit_delta
        # A regular subsample of the lit samples is as robust and several times cheaper.
        step = max(1, int(lit.sum()) // config.lit_color_samples)
        lit_samples = fit[np.flatnonzero(lit)[::step]]
        return delta, _Levelled(shading_rgb, shading, known, lit_samples, level)

    def _lit_level(
        self,
        log_shading: npt.NDArray[np.floating],
        lit: npt.NDArray[np.bool_],
        known: npt.NDArray[np.bool_],
        delta: npt.NDArray[np.float32],
    ) -> npt.NDArray[np.float32]:
        """Log lit shading level of every block: a quadratic in image coordinates fitted to
        the log shading of the fit blocks, refitted without those well below it (shadows
        the votes missed). Arguments are (F,) over the fit blocks."""
        # Terms-major (6, F) normal equations, kept up to date by the samples whose weight
        # changes (a few hundred a refit) instead of summed over all of them each time.
        terms = self._fit_terms
        usable = known & (delta >= 0.5)
        kept = lit
        # Most samples are lit: all samples' normal matrix less the few that are not.
        normal = self._fit_normal - _normal_sums(terms, log_shading, ~kept)[0]
        rhs = terms @ np.where(kept, log_shading, 0.0)
        regularizer = 1e-9 * np.eye(len(terms))
        for _ in range(self.config.level_iterations - 1):
            log_level = np.linalg.solve(normal + regularizer, rhs) @ terms
            refit = usable & (log_shading - log_level > -self.config.level_shadow_log)
            added, add_rhs = _normal_sums(terms, log_shading, refit & ~kept)
            removed, remove_rhs = _normal_sums(terms, log_shading, kept & ~refit)
            normal, rhs, kept = normal + added - removed, rhs + add_rhs - remove_rhs, refit
        coefficients = np.linalg.solve(normal + regularizer, rhs).astype(np.float32)
        return coefficients @ self._level_terms


def _normal_sums(
    terms: npt.NDArray[np.float64],
    values: npt.NDArray[np.floating],
    rows: npt.NDArray[np.bool_],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Normal matrix (T, T) and right-hand side (T,) of the least-squares fit of ``values``
    by the (T, N) ``terms`` over the True samples of ``rows``."""
    picked = terms[:, rows]
    return picked @ picked.T, picked @ values[rows]


def _quadratic_terms(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float64]:
    """(6, N) terms 1, u, v, u², uv, v² of the image coordinates, scaled to [-1, 1], of the
    True pixels of ``mask``."""
    rows, cols = np.nonzero(mask)
    u = 2 * cols / mask.shape[1] - 1
    v = 2 * rows / mask.shape[0] - 1
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v]).astype(np.float64)
