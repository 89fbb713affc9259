"""Greedy choice of the lights whose shadow maps explain a ratio map (Jiddi et al., 3.2).

Each round takes the best-correlated map, then drops it and the pixels in its shadow, until
the best coefficient falls below a threshold or enough lights are chosen. Besides the grid
candidates, the pool holds the maps of lights tracked from earlier frames (at their refined
positions); those win ties within a margin and stay while above a lower threshold, which is
the hysteresis that keeps a static light from flickering or being re-estimated every frame.
A tracked light whose shadow an earlier pick of the frame covers (a moving light passing over
it) is judged on the whole map, as too few of its pixels are left to judge it on.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.solve.correlate import SHADOW_LEVEL, Matching

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    from lightest.solve.correlate import ShadowBank

    Array = npt.NDArray[np.float64]

    #: Called on a grid pick with (sub-grid position, candidate index, maps chosen so far,
    #: and a test of whether a position is too near a light chosen so far, which the pick
    #: is passed over for); returns the refined position and its (N,) visibility.
    Refiner = Callable[
        [Array, int, list[np.ndarray], Callable[[Array], bool]], tuple[Array, np.ndarray]
    ]


@dataclass(frozen=True)
class SelectConfig:
    """Options of the greedy selection.

    ``max_lights``: most lights per frame. ``threshold``: least coefficient of a new light
    (0.17: the soft ratio keeps weak lights' shadows, see docs/tuning.md);
    ``keep_threshold``: least coefficient of a tracked light. ``track_margin``: a tracked map
    is preferred unless a grid candidate beats it by this much. ``min_shadow_fraction``: least
    share of the remaining pixels a map must shadow to count. ``merge_distance`` (m): a
    tracked light this close to a chosen grid candidate is taken to be that light, moved.
    ``coarse_winners``: coarse candidates whose neighbourhoods are rescored exactly;
    ``subgrid_neighbours``: candidates the sub-grid centroid spans. ``min_separation`` (m)
    and ``min_angle`` (degrees, seen from the scene centre): a new light nearer than either
    to one already chosen in the frame is the same light's shadow fringe (occluders that do
    not quite reproduce the real ones leave one; shadows pin a light's direction far better
    than its distance): it is passed over, up to ``max_rejections`` times a frame.
    """

    max_lights: int = 3
    threshold: float = 0.17
    keep_threshold: float = 0.15
    track_margin: float = 0.02
    min_shadow_fraction: float = 0.002
    merge_distance: float = 0.5
    coarse_winners: int = 3
    subgrid_neighbours: int = 12
    min_separation: float = 0.4
    min_angle: float = 10.0
    max_rejections: int = 2


class Pick(NamedTuple):
    """One chosen light: ``track`` is its tracked light's id (None for a grid candidate),
    ``candidate`` its grid index (None for a tracked map); ``position`` (3,) and
    ``visibility`` (N,) are where the light is taken to be and its map there."""

    track: int | None
    candidate: int | None
    correlation: float
    position: Array
    visibility: npt.NDArray[np.float32]


def too_near(
    positions: npt.ArrayLike,
    position: npt.ArrayLike,
    config: SelectConfig,
    centre: npt.ArrayLike | None = None,
) -> npt.NDArray[np.bool_]:
    """Which (K, 3) ``positions`` are too near ``position`` to be another light: within
    ``config.min_separation``, or within ``config.min_angle`` of its direction from
    ``centre`` (distance alone without one)."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    position = np.asarray(position, dtype=np.float64)
    near = np.linalg.norm(positions - position, axis=1) < config.min_separation
    if centre is None:
        return near
    rays = positions - np.asarray(centre, dtype=np.float64)
    ray = position - np.asarray(centre, dtype=np.float64)
    lengths = np.linalg.norm(rays, axis=1) * np.linalg.norm(ray)
    cosine = rays @ ray / np.maximum(lengths, 1e-12)
    return near | (cosine > np.cos(np.radians(config.min_angle)))


def near_any(
    chosen: list[Array], config: SelectConfig, centre: npt.ArrayLike | None, position: Array
) -> bool:
    """Whether ``position`` is too near any of the ``chosen`` positions to be another light."""
    return bool(chosen) and bool(too_near(chosen, position, config, centre).any())


def subgrid_position(positions: Array, correlations: Array) -> Array:
    """Correlation-weighted centroid (3,) of a candidate and its (K, 3) neighbours.

    Weights are the squared coefficients above the neighbourhood's lowest, so the estimate
    leans toward the side where correlation is higher instead of snapping to the grid.
    """
    weights = np.clip(correlations - correlations.min(), 0.0, None) ** 2
    if weights.sum() <= 0.0:
        return np.array(positions[0], dtype=np.float64)
    return weights @ positions / weights.sum()


def _best_candidate(
    bank: ShadowBank, matching: Matching, taken: npt.NDArray[np.bool_], config: SelectConfig
) -> tuple[int, float]:
    """The best bank candidate: coarse winners first, then exact rescoring around them."""
    least = config.min_shadow_fraction
    coarse_r, coarse_share = matching.coarse_correlations()
    coarse_r[coarse_share < least] = -np.inf
    top = bank.coarse[np.argsort(coarse_r)[-config.coarse_winners :]]
    local = np.unique(bank.neighbours[top])
    local_r, local_share = matching.rescore(local)
    local_r[taken[local] | (local_share < least)] = -np.inf
    best = int(np.argmax(local_r))
    return int(local[best]), float(local_r[best])


def select_lights(
    bank: ShadowBank,
    delta: npt.ArrayLike,
    *,
    pool: Array | None = None,
    pool_maps: npt.NDArray[np.floating] | None = None,
    config: SelectConfig | None = None,
    refine: Refiner | None = None,
    centre: npt.ArrayLike | None = None,
    fringe: set[int] | None = None,
    pool_seen: npt.NDArray[np.bool_] | None = None,
    pool_ids: npt.ArrayLike | None = None,
) -> list[Pick]:
    """Lights explaining the (N,) ratio map ``delta`` (NaN = unknown), best first.

    ``pool``: (K, 3) positions of tracked lights and ``pool_maps`` their (K, N) visibility.
    ``refine`` moves a grid pick off the grid before its shadow pixels are dropped.
    ``centre``: the scene centre, which the lights' directions are seen from.
    ``fringe``: grid candidates known to refine onto a chosen light, passed over without
    refining them again (which is what a rejection costs); this frame's rejections are added.
    ``pool_seen``: (K,) the tracked lights chosen in the last frame (all if None); only those
    keep their coefficient on the whole map when this frame's picks cover their shadows (an
    older track there is where a moving light was). ``pool_ids`` (K,): the tracked lights'
    ids, which their picks carry (pool indices if None).
    """
    config = SelectConfig() if config is None else config
    matching = Matching(bank, delta)
    pool = np.zeros((0, 3)) if pool is None else np.asarray(pool, dtype=np.float64)
    pool_maps = np.asarray(
        np.ones(0) if pool_maps is None else pool_maps, dtype=np.float32
    ).reshape(len(pool), bank.n_pixels)
    open_pool = np.ones(len(pool), dtype=bool)
    seen = np.ones(len(pool), dtype=bool) if pool_seen is None else np.asarray(pool_seen)
    ids = np.arange(len(pool)) if pool_ids is None else np.asarray(pool_ids)
    taken = np.zeros(bank.n_candidates, dtype=bool)
    fringe = set() if fringe is None else fringe
    picks: list[Pick] = []
    rejected = 0
    while len(picks) < config.max_lights:
        if picks:
            matching.drop(picks[-1].visibility < SHADOW_LEVEL)
        if matching.n <= 0:
            break
        best, grid_r = _best_candidate(bank, matching, taken, config)
        pool_r, pool_c = matching.correlate(pool_maps)
        if not picks:
            whole_r, whole_c = pool_r, pool_c
        # A tracked shadow that this frame's picks cover leaves too few pixels to judge it
        # on: it keeps the coefficient it had on the whole map, before any was dropped,
        # unless it lies by one of those picks (the same light, seen where it was).
        least = config.min_shadow_fraction
        covered = seen & (pool_c < least) & (whole_c >= least)
        for pick in picks:
            covered &= ~too_near(pool, pick.position, config, centre)
        pool_r = np.where(covered, whole_r, pool_r)
        pool_r[~open_pool | ((pool_c < least) & ~covered)] = -np.inf
        tracked = int(np.argmax(pool_r)) if len(pool) else -1
        if (
            tracked >= 0
            and pool_r[tracked] >= config.keep_threshold
            and (pool_r[tracked] + config.track_margin >= grid_r or grid_r < config.threshold)
        ):
            open_pool[tracked] = False
            pick = Pick(
                int(ids[tracked]), None, float(pool_r[tracked]), pool[tracked], pool_maps[tracked]
            )
        elif grid_r >= config.threshold and picks and best in fringe:
            taken[best] = True
            rejected += 1
            if rejected > config.max_rejections:
                break
            continue
        elif grid_r >= config.threshold:
            taken[best] = True
            near = bank.neighbours[best, : config.subgrid_neighbours]
            position = subgrid_position(bank.positions[near], matching.rescore(near)[0])
            visibility, correlation = bank.visibility(best), grid_r
            passed_over = functools.partial(near_any, [p.position for p in picks], config, centre)
            if refine is not None:
                position, visibility = refine(
                    position, best, [p.visibility for p in picks], passed_over
                )
                correlation = float(matching.correlate(visibility[None])[0][0])
            if passed_over(position):
                rejected += 1
                fringe.add(best)
                if rejected > config.max_rejections:
                    break
                continue
            open_pool &= np.linalg.norm(pool - position, axis=1) >= config.merge_distance
            pick = Pick(None, best, correlation, position, visibility)
        else:
            break
        picks.append(pick)
        taken |= too_near(bank.positions, pick.position, config, centre)
    return picks
