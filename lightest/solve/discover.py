"""Where a light that jumped went, on the frame path: a dense bank of directions.

The live solver (:mod:`lightest.pipeline.background`) answers for a frame some frames after
it was taken; a lamp that jumps meanwhile leaves its old map, which explains nothing, and
the frame path reports no light until the answer comes. Shadows pin a light's direction
from the scene far better than its distance, and a shadow's shape hardly depends on the
distance: so a bank of a few thousand directions at one radius, their shadows pooled into
blocks, finds the new direction with one product per frame (a few milliseconds), and the
light keeps the distance it had until the solver's answer gives a better one.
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
    own map there; ``change``: least change of a block's mean ratio between frames that
    starts a search; ``clear``: least mean visibility of a block under
    another light for it to count as lit by them all. ``enabled``: off leaves a jumped light
    unreported until the solver finds it."""

    count: int = 4096
    block: int = 8
    min_correlation: float = 0.9
    margin: float = 0.05
    change: float = 0.02
    clear: float = 0.95
    enabled: bool = True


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
        c, e = (self.shadows @ np.stack([inside, values], axis=1)).T
        q = self.squares @ inside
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

    def moved(
        self, ratio: npt.NDArray[np.float32], maps: list[npt.NDArray[np.floating]]
    ) -> tuple[int, Array] | None:
        """Of the lights whose (N,) ``maps`` are given, the one whose own shadow explains the
        (B,) block ``ratio`` least, and the direction (3,) from the centre of a shadow that
        explains it by ``config.margin`` better, where no other light shadows the plane;
        None if there is none."""
        if not maps:
            return None
        lit = np.nan_to_num(np.asarray(self.to_blocks(np.stack(maps, axis=1)), np.float32), nan=1.0)
        clear = lit >= self.config.clear
        # (K, B): the blocks no light but the k-th shadows.
        alone = np.stack([np.delete(clear, k, axis=1).all(axis=1) for k in range(len(maps))])
        alone &= np.isfinite(ratio)
        own = [_correlation(1.0 - lit[mask, k], ratio[mask]) for k, mask in enumerate(alone)]
        worst = int(np.argmin(own))
        found = self.bank.best(ratio, alone[worst])
        if found is None or found.correlation < max(
            self.config.min_correlation, own[worst] + self.config.margin
        ):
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
