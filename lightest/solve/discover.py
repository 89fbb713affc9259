"""Where a light that jumped went, on the frame path: a dense bank of directions.

The live solver (:mod:`lightest.pipeline.background`) answers for a frame some frames after
it was taken; a lamp that jumps meanwhile leaves its old map, which explains little, and
the frame path reports it at its old position, or not at all, until the answer comes.
Shadows pin a light's direction from the scene far better than its distance, and a shadow's
shape hardly depends on the distance: so a bank of a few thousand directions at one radius,
their shadows pooled into blocks, finds the new direction with one product per frame (a few
milliseconds), and the light keeps the distance it had until the solver's answer gives a
better one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.shadows.candidates import candidate_lights
from lightest.solve.correlate import pearson

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DiscoverConfig:
    """``count`` directions, spread evenly over the sky above the plane; their shadows
    pooled into blocks of ``block`` x ``block`` working samples. ``min_correlation``: least
    Pearson coefficient of a direction's shadow with the ratio map (over the blocks no other
    light shadows) for it to be taken, and ``margin``: by how much it must beat the light's
    own map there; ``max_own``: a light whose own map explains its shadow better than this
    moved a little if at all, and is left to the solver (no search); ``change``: least
    change of a block's mean ratio between frames that starts a search; ``clear``: least
    mean visibility of a block under another light for it to count as lit by them all.
    ``enabled`` (off by default, see docs/tuning.md: searched on every frame whose shadows
    moved, it cost the live frame path 4-6 ms at the median; searched only for a light
    whose edges the follow lost (:mod:`lightest.solve.follow`), it found one jump of the
    motion bench's twelve in its own frame, and its bank takes 2.7 s to build): off, a
    jumped light keeps its old position, or goes unreported, until the solver has seen the
    jump."""

    count: int = 4096
    block: int = 8
    min_correlation: float = 0.9
    margin: float = 0.05
    max_own: float = 0.7
    change: float = 0.02
    clear: float = 0.95
    enabled: bool = False


class Found(NamedTuple):
    """A direction (3,) unit vector from the centre and its ``correlation``."""

    direction: Array
    correlation: float


@dataclass(frozen=True)
class DirectionBank:
    """(D, 3) unit ``directions`` from ``centre`` and their ``shadows`` (D, B): one minus
    the mean visibility of each of B blocks of the samples, and their squares."""

    centre: Array
    directions: Array
    shadows: npt.NDArray[np.float32]
    squares: npt.NDArray[np.float32]

    @classmethod
    def build(
        cls,
        render: Callable[[Array], npt.NDArray[np.generic]],
        pool: Callable[[npt.NDArray[np.floating]], npt.NDArray[np.floating]],
        plane: tuple[Array, float],
        centre: Array,
        radius: float,
        config: DiscoverConfig,
    ) -> DirectionBank:
        """The bank of a scene: ``render`` gives the visibility (K, M) of (K, 3) positions
        on the samples, ``pool`` takes (M, ...) values of them to the B blocks; ``plane``:
        its (normal, offset); the directions' shadows are those of lights ``radius`` (m)
        from ``centre``."""
        normal, offset = plane
        positions = candidate_lights(
            normal, offset, centre, count=config.count, radii=(radius,), weights=None
        ).astype(np.float64)
        rays = positions - centre
        directions = rays / np.linalg.norm(rays, axis=1)[:, None]
        visibility = np.asarray(render(positions), dtype=np.float32)
        shadows = np.ascontiguousarray(1.0 - np.asarray(pool(visibility.T), np.float32).T)
        # Blocks the plane mask leaves empty read as lit.
        shadows = np.nan_to_num(shadows, nan=0.0)
        return cls(np.asarray(centre, np.float64), directions, shadows, np.square(shadows))

    def best(self, ratio: npt.NDArray[np.floating], usable: npt.NDArray[np.bool_]) -> Found | None:
        """The direction whose shadow best explains the (B,) block ``ratio`` over the
        ``usable`` blocks (finite ones only), or None without two of them."""
        usable = usable & np.isfinite(ratio)
        if usable.sum() < 2:
            return None
        inside = usable.astype(np.float32)
        values = np.where(usable, ratio, 0.0).astype(np.float32)
        # Three products with vectors: on two cores faster than one with a (B, 2) matrix.
        c, e, q = self.shadows @ inside, self.shadows @ values, self.squares @ inside
        n, d_sum = float(inside.sum()), float(values.sum(dtype=np.float64))
        d_squares = float(np.square(values, dtype=np.float64).sum())
        r = pearson(c, e, q, n, d_sum, d_squares)
        best = int(np.argmax(r))
        return Found(self.directions[best], float(r[best]))


class Discovery:
    """A scene's :class:`DirectionBank` and ``to_blocks``, which takes (N, ...) values of the
    working samples to its blocks: where a light whose map no longer explains its shadow
    went."""

    def __init__(
        self,
        bank: DirectionBank,
        to_blocks: Callable[[npt.NDArray[np.floating]], npt.NDArray[np.floating]],
        config: DiscoverConfig,
    ) -> None:
        self.bank = bank
        self.to_blocks = to_blocks
        self.config = config

    def blocks(self, delta: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        """The (B,) block means of a (N,) ratio map."""
        return np.asarray(self.to_blocks(delta), dtype=np.float32)

    def changed(self, ratio: npt.NDArray[np.float32], before: npt.NDArray[np.float32]) -> bool:
        """Whether a shadow moved between two frames' block ratios: a block's mean changed
        by more than ``config.change`` (a light of the least reported share moving off or
        onto a whole block changes it by that share; sensor noise averages out)."""
        return bool(np.nanmax(np.abs(ratio - before), initial=0.0) > self.config.change)

    def lit(self, maps: list[npt.NDArray[np.floating]]) -> npt.NDArray[np.float32]:
        """(B, K) mean visibility per block of K lights' (N,) ``maps`` (1 where unknown):
        computed once per set of maps, the caller keeps it while they stay."""
        if not maps:
            return np.ones((len(self.bank.shadows[0]), 0), dtype=np.float32)
        pooled = np.asarray(self.to_blocks(np.stack(maps, axis=1)), np.float32)
        return np.nan_to_num(pooled, nan=1.0)

    def moved(
        self, ratio: npt.NDArray[np.float32], lit: npt.NDArray[np.float32]
    ) -> tuple[int, Array] | None:
        """Of the lights whose block visibility ``lit`` (B, K) is given (:meth:`lit`), the
        one whose own shadow explains the (B,) block ``ratio`` least, and the direction (3,)
        from the centre of a shadow that explains it by ``config.margin`` better, where no
        other light shadows the plane; None if there is none."""
        if not lit.shape[1]:
            return None
        clear = lit >= self.config.clear
        # (K, B): the blocks no light but the k-th shadows.
        alone = np.stack([np.delete(clear, k, axis=1).all(axis=1) for k in range(lit.shape[1])])
        alone &= np.isfinite(ratio)
        own = [_correlation(1.0 - lit[mask, k], ratio[mask]) for k, mask in enumerate(alone)]
        worst = int(np.argmin(own))
        if own[worst] > self.config.max_own:  # moved a little, if at all: the solver's
            return None
        least = max(self.config.min_correlation, own[worst] + self.config.margin)
        found = self.bank.best(ratio, alone[worst])
        if found is None or found.correlation < least:
            return None
        return worst, found.direction

    def position(self, direction: Array, old: Array) -> Array:
        """A light at ``old`` moved to ``direction`` from the centre, at the same distance."""
        centre = self.bank.centre
        return centre + direction * float(np.linalg.norm(old - centre))


def _correlation(shadow: npt.NDArray[np.floating], ratio: npt.NDArray[np.floating]) -> float:
    """Pearson coefficient of a shadow with darkness (0 without two distinct values)."""
    if len(ratio) < 2 or np.ptp(shadow) == 0 or np.ptp(ratio) == 0:
        return 0.0
    return float(-np.corrcoef(shadow, ratio)[0, 1])
