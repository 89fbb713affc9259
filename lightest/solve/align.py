"""Small light moves by Gauss-Newton on shadow-edge alignment, a few renders a step.

Where a light's shadow falls, its edge in the frame is where the ratio crosses halfway
between lit and that shadow's depth, both taken within a region that the same other lights
shadow (inside another light's shadow, the lit level is lower, the depth the same). Each
such observed edge sample should lie on the edge of the light's rendered shadow, so its
signed distance to the rendered edge (in samples) is a residual. Moving the light moves the
rendered edge smoothly, by an amount each sample's silhouette point sets (a point low on an
occluder moves its shadow little, a high one much): the residuals' derivatives by the
light's position are taken from maps rendered a little off it, across the direction from
the scene centre, where shadows resolve a move best (along it they hardly change, and the
joint falloff fit fixes the distance). One step is a robust, damped least-squares solve of
those two coordinates: three maps in one render call, two distance transforms each, no
search.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.solve.correlate import SHADOW_LEVEL

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.shadows import SampleGrid
    from lightest.solve.refine import Render

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class AlignConfig:
    """``offset`` (m): how far off the light the derivative maps are rendered; ``band``
    (samples): observed edge samples farther than this from the rendered edge are another
    shadow's; ``huber`` (samples): residuals beyond it weigh less; ``max_step`` (m): the
    longest step taken; ``tol`` (m): a shorter step counts as none; ``still_steps``: that
    many in a row settle the light, as do ``max_steps`` in all (a light that moves on is
    noticed again by its probes); ``min_edge``: fewest observed edge samples a step
    needs; ``min_depth``: least ratio step between lit and the light's shadow (less is no
    shadow); ``damping``: Levenberg-Marquardt damping, relative to the normal matrix's trace.
    ``enabled``: on, a light whose probes say it moved is followed by these steps instead
    of a local search (off by default: on the motion suite's tuned seeds, with a budget of
    6, it followed a moving light 3.4 cm off at the median against 3.0 cm, the first
    estimate after a jump 0.13 m off against 0.21 m, settling in 8 frames against 6)."""

    offset: float = 0.06
    band: float = 6.0
    huber: float = 1.0
    max_step: float = 0.15
    tol: float = 0.004
    still_steps: int = 2
    max_steps: int = 8
    min_edge: int = 24
    min_depth: float = 0.05
    damping: float = 1e-3
    enabled: bool = False


class Aligned(NamedTuple):
    """One step: the light's new ``position`` (3,), its map ``visibility`` (N,) rendered at
    the position the step started from, the step's length (m) and the edge samples used."""

    position: Array
    visibility: npt.NDArray[np.float32]
    step: float
    edge: int


def lateral_axes(position: Array, centre: Array | None) -> Array:
    """(2, 3) unit directions across the ray from ``centre`` (the origin if None) to the
    light."""
    ray = np.asarray(position, dtype=np.float64) - (0.0 if centre is None else centre)
    ray /= max(float(np.linalg.norm(ray)), 1e-12)
    return np.linalg.svd(ray[None])[2][1:]


def at_distance(points: npt.ArrayLike, centre: Array, distances: npt.ArrayLike) -> Array:
    """``points`` (..., 3) moved along their rays from ``centre`` to ``distances`` (...)
    from it: a light whose shadow gives its direction, at a distance known otherwise."""
    rays = np.asarray(points, dtype=np.float64) - centre
    lengths = np.linalg.norm(rays, axis=-1, keepdims=True)
    return centre + rays * np.asarray(distances, dtype=np.float64)[..., None] / lengths


class EdgeModel(NamedTuple):
    """A light's shadow edge linearised about ``position`` (3,), across the ray from the
    scene centre (``axes`` (2, 3)): on the ``samples`` (M,) within ``band`` + 1 of the edge
    of its map's shadow there (where any edge residual lies), the signed distances (3, M) in
    samples to the edges of that map's shadow and of the maps rendered ``offset`` m along
    each axis, and each sample's eight ``neighbours`` (M, 8) among them (M where there is
    none); ``own``: the light's map at ``position`` where it is kept with the model (the
    frame path's, :mod:`lightest.solve.follow`), else None."""

    position: Array
    axes: Array
    samples: npt.NDArray[np.intp]
    distances: npt.NDArray[np.float32]
    neighbours: npt.NDArray[np.int32]
    offset: float
    own: npt.NDArray[np.float32] | None = None


def edge_maps(
    position: npt.ArrayLike, centre: npt.ArrayLike | None, offset: float
) -> tuple[Array, Array]:
    """The ``axes`` (2, 3) across the ray from ``centre`` to the light at ``position``
    and the positions (2, 3) ``offset`` along them that an :class:`EdgeModel`'s maps are
    rendered at (after the light's own)."""
    position = np.asarray(position, dtype=np.float64)
    axes = lateral_axes(position, None if centre is None else np.asarray(centre, np.float64))
    return axes, position + offset * axes


def edge_model(
    position: npt.ArrayLike,
    axes: Array,
    maps: npt.ArrayLike,
    grid: SampleGrid,
    config: AlignConfig,
) -> EdgeModel:
    """The :class:`EdgeModel` of the light at ``position`` from its (3, N) ``maps`` there
    and :func:`edge_maps` off it: a distance transform each."""
    reach = int(np.ceil(config.band)) + 1
    shadows = np.asarray(maps) < SHADOW_LEVEL
    distances = np.stack([grid.signed_distance(shadow, reach=reach) for shadow in shadows])
    samples = np.flatnonzero(np.abs(distances[0]) <= reach)
    return EdgeModel(
        np.asarray(position, dtype=np.float64),
        axes,
        samples,
        distances[:, samples],
        _neighbours(grid, samples),
        config.offset,
    )


def _neighbours(grid: SampleGrid, samples: npt.NDArray[np.intp]) -> npt.NDArray[np.int32]:
    """(M, 8) index among ``samples`` of each one's eight neighbours on the grid, M where
    the neighbour is not one of them."""
    rows, cols = (axis[samples] for axis in grid.pixels)
    height, width = grid.mask.shape
    index = np.full((height + 2, width + 2), len(samples), dtype=np.int32)
    index[rows + 1, cols + 1] = np.arange(len(samples))
    steps = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    return np.stack([index[rows + 1 + dr, cols + 1 + dc] for dr, dc in steps], axis=1)


#: Fewest samples on each side of a light's rendered shadow edge in one region (see
#: :func:`observed_edge`) whose medians tell its lit and shadowed levels there.
MIN_REGION_SIDE = 8


def observed_edge(
    delta: npt.NDArray[np.float32],
    model: EdgeModel,
    regions: npt.NDArray[np.integer],
    *,
    min_depth: float = 0.05,
) -> npt.NDArray[np.bool_]:
    """(M,) of the model's samples, those just inside the light's shadow edge in the
    frame: in each of the ``regions`` (N,) (samples of one value see the same other
    lights' shadows; negative: not used), those below halfway between the median ratios
    outside and inside the light's rendered shadow there, next to a known one above it.
    A region whose two medians differ by less than ``min_depth`` shows no shadow of this
    light (none where no region does: the light is out)."""
    near = np.asarray(delta[model.samples], dtype=np.float32)
    region = np.asarray(regions)[model.samples]
    known = (region >= 0) & np.isfinite(near)
    shadow = model.distances[0] < 0
    dark, used = np.zeros_like(shadow), np.zeros_like(shadow)
    for value in np.unique(region[known]):
        here = known & (region == value)
        inside, outside = here & shadow, here & ~shadow
        if inside.sum() < MIN_REGION_SIDE or outside.sum() < MIN_REGION_SIDE:
            continue
        lit, shaded = float(np.median(near[outside])), float(np.median(near[inside]))
        if lit - shaded < min_depth:
            continue  # no shadow of this light here
        dark |= here & (near < 0.5 * (lit + shaded))
        used |= here
    bright = np.append(used & ~dark, False)  # the last: no neighbour there
    # Next to a known lit sample (diagonals included): unknown samples make no edge.
    rows = np.flatnonzero(dark)
    edge = np.zeros_like(dark)
    edge[rows] = bright[model.neighbours[rows]].any(axis=1)
    return edge


class EdgeStep(NamedTuple):
    """One Gauss-Newton step of shadow-edge alignment: the ``move`` (3,) off the model's
    position, the observed edge samples it used (``edges``), and its standard ``error``
    (m, the root of its two axes' variances summed: the residuals' weighted scatter through
    the inverse normal matrix; NaN where too few edges were seen). A far or faint lamp's
    few, shallow edges give a step centimetres off from frame to frame, a near lamp's
    millimetres."""

    move: Array
    edges: int
    error: float


def edge_move(
    model: EdgeModel,
    delta: npt.NDArray[np.float32],
    *,
    regions: npt.NDArray[np.integer] | None = None,
    config: AlignConfig | None = None,
) -> EdgeStep:
    """The step off ``model.position`` that puts the light's shadow edge on the (N,) ratio
    map ``delta``'s (zero move with fewer than ``config.min_edge`` edge samples);
    ``regions``: see :func:`observed_edge` (one region of all samples if None). No
    render: the frame path can take it."""
    config = AlignConfig() if config is None else config
    regions = np.zeros(len(delta), dtype=np.int64) if regions is None else regions
    distances = model.distances
    edge = observed_edge(delta, model, regions, min_depth=config.min_depth)
    edge &= np.abs(distances[0]) <= config.band
    count = int(edge.sum())
    if count < config.min_edge:
        return EdgeStep(np.zeros(3), count, np.nan)
    # The observed edge samples lie half a sample inside the rendered shadow when aligned.
    own = distances[0][edge].astype(np.float64)
    residual = own + 0.5
    jacobian = np.stack([(d[edge] - own) / model.offset for d in distances[1:]], 1)
    weights = np.minimum(1.0, config.huber / np.maximum(np.abs(residual), 1e-12))
    normal = jacobian.T @ (jacobian * weights[:, None])
    normal += config.damping * np.trace(normal) * np.eye(2) + 1e-12 * np.eye(2)
    step = -np.linalg.solve(normal, jacobian.T @ (weights * residual))
    move = step @ model.axes
    length = float(np.linalg.norm(move))
    if length > config.max_step:
        move *= config.max_step / length
    left = residual + jacobian @ step
    variance = float(weights @ np.square(left)) / max(count - len(step), 1)
    return EdgeStep(move, count, float(np.sqrt(variance * np.trace(np.linalg.inv(normal)))))


def align_step(
    position: npt.ArrayLike,
    delta: npt.ArrayLike,
    render: Render,
    grid: SampleGrid,
    *,
    regions: npt.NDArray[np.integer] | None = None,
    centre: npt.ArrayLike | None = None,
    config: AlignConfig | None = None,
) -> Aligned:
    """One Gauss-Newton step of the light at ``position`` (3,) toward where its shadow's
    edge is in the (N,) ratio map ``delta``. ``regions`` (N,): which other lights shadow
    each sample (see :func:`observed_edge`; one region of all if None); ``grid``: the
    samples' layout."""
    config = AlignConfig() if config is None else config
    position = np.asarray(position, dtype=np.float64)
    axes, off = edge_maps(position, centre, config.offset)
    maps = render(np.concatenate([position[None], off]))
    model = edge_model(position, axes, maps, grid, config)
    delta = np.asarray(delta, dtype=np.float32)
    move, count, _ = edge_move(model, delta, regions=regions, config=config)
    own = np.asarray(maps[0], dtype=np.float32)
    return Aligned(position + move, own, float(np.linalg.norm(move)), count)
