"""Continuous light positions: a batched pattern search on the partial correlation.

A grid candidate is only as close as the grid spacing (tens of cm), so each new or moved light
is moved off the grid by maximising the partial correlation of its rendered shadow map with the
ratio map, given the ambient and the maps of the lights already chosen: the Pearson coefficient
after both are regressed on ``[1, O_others]``. With no other lights that is plain Pearson.
Binary maps make the objective a fine staircase, so the search is derivative-free: each round
renders, in one call, the 14 points of a cube stencil (faces and corners) and the maximiser of a
quadratic fitted to the previous round, moves to the best, and halves the step on no gain.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, cast

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

    #: Visibility (K, N) in [0, 1] of the working pixels for (K, 3) light positions (uint8
    #: 0 or 1 from a shadow renderer).
    Render = Callable[[Array], npt.NDArray[np.floating | np.uint8]]


def stencil(dims: int) -> Array:
    """(2 dims + 2^dims, dims) unit probe directions of one round: the faces and the corners
    of a cube (14 in three dimensions)."""
    faces = np.concatenate([np.eye(dims), -np.eye(dims)])
    corners = np.array(list(itertools.product((-1, 1), repeat=dims))) / np.sqrt(dims)
    return np.concatenate([faces, corners])


@dataclass(frozen=True)
class RefineConfig:
    """Options of the pattern search: ``step`` (m) first probe distance, None for half the
    candidate spacing; ``lateral``: a light found anew is searched for across its direction
    from the scene centre alone (its distance left to a fit of the shading's falloff);
    ``min_step`` (m) where it stops, ``max_rounds`` render calls at most (8 mm and 12: the
    joint fit of the shading gives the distances, the search need only pin the directions;
    see docs/tuning.md); ``max_stretch`` longest stencil axis over the shortest;
    ``abandon_moves``: moves in a row onto positions the caller will discard that end the
    search."""

    step: float | None = None
    lateral: bool = False
    min_step: float = 0.008
    max_rounds: int = 12
    max_stretch: float = 16.0
    abandon_moves: int = 3


class Refined(NamedTuple):
    """A refined light: ``position`` (3,), its ``visibility`` (N,) and ``correlation``."""

    position: Array
    visibility: npt.NDArray[np.float32]
    correlation: float
    renders: int


class PartialCorrelation:
    """Partial correlation of shadow maps with a ratio map given ambient and other lights.

    ``delta``: (N,) ratio, NaN where unknown; ``others``: (N,) visibility of lights already
    chosen. Pixels without a ratio are left out.
    """

    def __init__(
        self, delta: npt.ArrayLike, others: Sequence[npt.NDArray[np.floating]] = ()
    ) -> None:
        delta = np.asarray(delta, dtype=np.float64)
        self.valid = np.isfinite(delta)
        d = delta[self.valid]
        basis = np.column_stack([np.ones(len(d))] + [np.asarray(o)[self.valid] for o in others])
        q, r = np.linalg.qr(basis)
        # Drop directions of (near) collinear maps so the projection stays well defined.
        self.basis = q[:, np.abs(np.diag(r)) > 1e-9 * max(1.0, abs(r[0, 0]))]
        self.residual = d - self.basis @ (self.basis.T @ d)
        self.residual_norm = float(np.linalg.norm(self.residual))
        # Basis, residual and validity on all N pixels, zero where the ratio is unknown: a
        # map's products with them need no gathering of its valid pixels first.
        self._weights = np.zeros((len(delta), self.basis.shape[1] + 2))
        self._weights[self.valid] = np.column_stack([self.basis, self.residual, np.ones(len(d))])

    def __call__(self, visibility: npt.NDArray[np.floating | np.integer]) -> Array:
        """Partial coefficients (K,) of (K, N) maps; 0 where a map is explained by the basis.

        A search's maps differ from one another on a few pixels only (1-2 % of them around a
        shadow's edge), so the first map's products are taken once and the others' as the
        first's plus their differences there.
        """
        maps = np.asarray(visibility)
        first = maps[0].astype(np.float64)
        differ = np.flatnonzero((maps != maps[0]).any(axis=0))
        change = maps[:, differ] - first[differ]
        weights, valid = self._weights[differ, :-1], self._weights[differ, -1]
        products = first @ self._weights[:, :-1] + change @ weights
        # Squares summed over the valid pixels: m^2 = first^2 + change * (change + 2 first).
        squares = first**2 @ self._weights[:, -1] + (change * (change + 2 * first[differ])) @ valid
        projected, along = products[:, :-1], products[:, -1]
        spread = squares - np.einsum("kb,kb->k", projected, projected)
        ok = spread > 1e-9 * np.count_nonzero(self.valid)
        scale = np.sqrt(np.where(ok, spread, 1.0)) * max(self.residual_norm, 1e-300)
        return np.where(ok, along / scale, 0.0)


def _quadratic_terms(s: Array) -> Array:
    """(P, T) monomials of a full quadratic in (P, D) offsets: 1, each coordinate, each
    square, each product of two."""
    pairs = list(itertools.combinations(range(s.shape[1]), 2))
    return np.column_stack([np.ones(len(s)), s, s * s, *[s[:, i] * s[:, j] for i, j in pairs]])


def _fit_model(offsets: Array, scores: Array) -> tuple[Array, Array]:
    """Gradient (D,) and Hessian (D, D) of a quadratic fitted to scores at (P, D) offsets."""
    dims = offsets.shape[1]
    # numpy's stubs lose the float64 of lstsq.
    c = cast("Array", np.linalg.lstsq(_quadratic_terms(offsets), scores, rcond=None)[0])
    hessian = np.diag(2 * c[1 + dims : 1 + 2 * dims])
    for k, (i, j) in enumerate(itertools.combinations(range(dims), 2)):
        hessian[i, j] = hessian[j, i] = c[1 + 2 * dims + k]
    return c[1 : 1 + dims], hessian


def _trust_step(gradient: Array, hessian: Array, radius: float) -> Array:
    """Maximiser (D,) of ``g.s + s.H.s / 2`` within ``radius``, solved in H's eigenbasis."""
    curvature, basis = np.linalg.eigh(-hessian)
    g = basis.T @ gradient
    if curvature.min() > 0 and np.linalg.norm(g / curvature) <= radius:
        return basis @ (g / curvature)
    lo = max(0.0, -float(curvature.min())) + 1e-12
    hi = lo + np.linalg.norm(g) / radius + 1.0
    for _ in range(60):
        lam = (lo + hi) / 2
        if np.linalg.norm(g / (curvature + lam)) > radius:
            lo = lam
        else:
            hi = lam
    return basis @ (g / (curvature + hi))


def _reshape(metric: Array, hessian: Array, max_ratio: float) -> Array:
    """Stencil axes (D, D) stretched along the flat directions of the fitted Hessian.

    The stiffest direction keeps unit length; a direction with curvature ``k`` gets
    ``sqrt(k_max / k)`` (at most ``max_ratio``), so every probe changes the score alike.
    """
    curvature, basis = np.linalg.eigh(-hessian)
    stiff = float(curvature.max())
    if stiff <= 0:
        return metric
    stretch = np.sqrt(stiff / np.clip(curvature, stiff / max_ratio**2, None))
    return metric @ basis @ np.diag(stretch)


class Search(NamedTuple):
    """A pattern search between two rounds, resumable on a later frame.

    ``starts`` (S, 3): positions the first round renders and starts from the best of (None
    once it ran); ``position`` (3,), its ``visibility`` on the search's samples and
    ``score``: the best so far; ``step`` (m) and ``metric`` (3, 3): the stencil's size and
    axes; ``proposal`` (0 or 1, 3): the last round's model maximiser; ``renders``: rounds
    run; ``discarded``: moves in a row onto positions the caller will discard.
    """

    starts: Array | None
    position: Array
    visibility: npt.NDArray[np.floating] | None
    score: float
    step: float
    metric: Array
    proposal: Array
    axes: Array
    renders: int = 0
    discarded: int = 0


def start_search(
    starts: npt.ArrayLike, *, step: float, axes: npt.ArrayLike | None = None
) -> Search:
    """A search from the best of the (S, 3) ``starts``, probing ``step`` metres first, along
    the (D, 3) orthonormal ``axes`` (all of space if None)."""
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    axes = np.eye(3) if axes is None else np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    dims = len(axes)
    return Search(starts, starts[0], None, -np.inf, step, np.eye(dims), np.zeros((0, 3)), axes)


def search_done(search: Search, config: RefineConfig) -> bool:
    """Whether ``search`` has converged, used its rounds or been abandoned."""
    return search.starts is None and (
        search.renders >= config.max_rounds
        or search.step < config.min_step
        or search.discarded >= config.abandon_moves
    )


def search_round(
    search: Search,
    render: Render,
    objective: PartialCorrelation,
    *,
    config: RefineConfig | None = None,
    abandon: Callable[[Array], bool] | None = None,
    rescore: bool = False,
) -> Search:
    """``search`` one round on: one render call. ``rescore``: the objective is not the one
    the search last ran on (a later frame's), so its best position is scored again first."""
    config = RefineConfig() if config is None else config
    if search.starts is not None:
        maps = render(search.starts)
        scores = objective(maps)
        best = int(np.argmax(scores))
        return search._replace(
            starts=None,
            position=search.starts[best],
            visibility=maps[best],
            score=float(scores[best]),
            renders=1,
        )
    position, step, metric, axes = search.position, search.step, search.metric, search.axes
    directions = stencil(len(axes))
    probes = np.concatenate([position + step * directions @ metric.T @ axes, search.proposal])
    if rescore:
        probes = np.concatenate([probes, position[None]])
    maps = render(probes)
    scores = objective(maps)
    score, visibility = search.score, search.visibility
    if rescore:
        score, visibility = float(scores[-1]), maps[-1]
        maps, scores, probes = maps[:-1], scores[:-1], probes[:-1]
    # The model of this round, in stencil units, proposes a point for the next one.
    offsets = np.concatenate([np.zeros((1, len(axes))), directions])
    gradient, hessian = _fit_model(offsets, np.concatenate([[score], scores[: len(directions)]]))
    proposal = position + step * (metric @ _trust_step(gradient, hessian, 2.0) @ axes)[None]
    metric = _reshape(metric, hessian, config.max_stretch)
    metric /= np.linalg.svd(metric, compute_uv=False).min()
    metric /= max(1.0, np.linalg.svd(metric, compute_uv=False).max() / config.max_stretch)
    discarded = search.discarded
    best = int(np.argmax(scores))
    if scores[best] > score + 1e-9:
        position, visibility, score = probes[best], maps[best], float(scores[best])
        discarded = discarded + 1 if abandon is not None and abandon(position) else 0
    else:
        step /= 2.0
    return Search(
        None,
        position,
        visibility,
        score,
        step,
        metric,
        proposal,
        axes,
        search.renders + 1,
        discarded,
    )


def refine_position(
    render: Render,
    objective: PartialCorrelation,
    starts: npt.ArrayLike,
    *,
    step: float,
    config: RefineConfig | None = None,
    abandon: Callable[[Array], bool] | None = None,
) -> Refined:
    """Best position near the (S, 3) ``starts``, searching from the best with ``step`` metres.

    Each round renders the stencil around the current best plus the maximiser of a quadratic
    fitted to the previous round (within twice the step), and halves the step on no gain.
    The stencil's axes follow the fitted curvature: light distance is far more weakly
    constrained than direction, and axis-aligned probes would stall on that ridge.
    ``abandon``: true of a position the caller will discard (on a light already chosen);
    ``config.abandon_moves`` moves in a row onto such positions end the search there.
    The search runs to its end here; :func:`search_round` runs it a round at a time.
    """
    config = RefineConfig() if config is None else config
    search = start_search(starts, step=step)
    while not search_done(search, config):
        search = search_round(search, render, objective, config=config, abandon=abandon)
    assert search.visibility is not None
    return Refined(
        search.position,
        np.asarray(search.visibility, dtype=np.float32),
        search.score,
        search.renders,
    )
