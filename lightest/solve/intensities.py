"""Light and ambient intensities from the ratio map (Jiddi et al., 3.3).

Over the pixels with a ratio, ``A L = delta`` with ``A = [1, O_1 .. O_k]`` and ``L = [L_a,
L_1 .. L_k]``, solved by iteratively reweighted least squares with Tukey's bisquare weights
(robust scale from the median absolute residual) under ``0 <= L <= 1`` and ``sum L = 1``.
Each weighted step is an exact small QP, solved by a primal active-set method; pixels whose
weight falls below a floor are dropped for the remaining iterations.

The paper's ratio is 1 on fully lit pixels by construction. Where the ratio is taken over an
*estimated* lit level, that level is known only up to a few percent at the reference point,
and a fixed scale then turns every lit pixel into a small residual, the robust scale follows
them and the few shadow pixels that tell ambient from light are cut as outliers. So by
default the scale is an unknown too: ``min ||delta - s A L||`` over ``s > 0`` and ``L`` on
the simplex, which is the non-negative QP in ``y = s L`` followed by ``L = y / sum y``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, cast

import numpy as np

from lightest.stats import robust_sigma

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Tukey bisquare tuning constant: 95 % efficiency under Gaussian noise.
TUKEY_C = 4.685


def simplex_qp(
    hessian: npt.ArrayLike, linear: npt.ArrayLike, *, simplex: bool = True, tol: float = 1e-12
) -> Array:
    """Minimise ``x·H·x / 2 - g·x`` subject to ``x >= 0`` and, if ``simplex``, ``sum x = 1``
    (primal active set).

    ``hessian``: (n, n) symmetric positive semi-definite; ``linear``: (n,). Exact up to
    rounding; a singular ``H`` (collinear maps) gets the least-norm step on its free set.
    """
    h = np.asarray(hessian, dtype=np.float64)
    g = np.asarray(linear, dtype=np.float64)
    n = len(g)
    x = np.full(n, 1.0 / n)
    fixed = np.zeros(n, dtype=bool)
    rows = int(simplex)
    for _ in range(4 * n + 8):
        free = np.flatnonzero(~fixed)
        if len(free) == n and not simplex:
            # Most fits' first and only step: no bound active, no sum row: H is the system.
            kkt, rhs = h, g
        else:
            kkt = np.zeros((len(free) + rows, len(free) + rows))
            kkt[: len(free), : len(free)] = h[np.ix_(free, free)]
            rhs = g[free]
            if simplex:
                kkt[:-1, -1] = kkt[-1, :-1] = 1.0
                rhs = np.append(rhs, 1.0)
        solution = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        target = np.zeros(n)
        target[free] = solution[: len(free)]
        if np.all(target[free] >= -tol):
            x = np.clip(target, 0.0, None)
            if not fixed.any():
                break  # no bound to release
            multipliers = h @ x - g + (solution[-1] if simplex else 0.0)
            multipliers[~fixed] = np.inf
            release = int(np.argmin(multipliers))
            if multipliers[release] >= -tol * max(1.0, float(np.abs(g).max())):
                break
            fixed[release] = False
        else:
            # Walk toward the equality-constrained optimum until a bound blocks.
            move = target - x
            blocking = np.flatnonzero(~fixed & (move < 0))
            ratios = x[blocking] / -move[blocking]
            x = np.clip(x + ratios.min() * move, 0.0, None)
            fixed[blocking[ratios <= ratios.min() + tol]] = True
            x[fixed] = 0.0
    return x / x.sum() if simplex else x


@dataclass(frozen=True)
class IntensityConfig:
    """IRLS options: ``iterations`` at most; ``tukey_c`` in robust-sigma units; pixels whose
    weight drops below ``drop_weight`` leave the fit; ``min_scale`` floors the robust sigma
    (ratio units) so exact data does not divide by zero; ``tol`` ends on a smaller change;
    ``max_pixels``: the fit runs on a regular subsample of at most this many pixels (a few
    unknowns need thousands of pixels, not the full map; None for all); ``free_scale``: the
    ratio's scale is fitted too (see the module docstring), else it is taken as exact.
    ``min_reported``: a light whose fitted share is below this stays tracked (and in the fit)
    but is not reported: a shadow that faint is the residue of mesh and sensor errors, which
    the selection's correlation cannot tell from a light. ``unseen_share``: nor is one fitted
    below this whose own shadow (where no other light's map has one) the frame shows lit,
    a median ratio over ``1 - min_reported`` (it is another light's shadow, completed: on
    held-out motion recording 201-1, a light of share 0.04-0.10 whose shadow lay 86 %
    inside another's, its own part at a ratio of 0.99, for 40 frames), nor one whose own
    shadow is darker than ``deepest_shadow`` times its share below 1: a light darkens its
    own shadow by about its share (its falloff across the table changes that by a third or
    so), and a shadow that deep is another light's, one whose map lags it (tuning-side
    motion recording 116-0 with a budget of 6: a light of share 0.02-0.06 whose own shadow
    was 10-29 times its share deep, where the moving light's shadow had gone; lights dimmed
    to 0.07-0.1 there and on 104-2 and 113-2: 0.8-0.9 times)."""

    iterations: int = 8
    tukey_c: float = TUKEY_C
    drop_weight: float = 0.01
    min_scale: float = 1e-3
    tol: float = 1e-4
    max_pixels: int | None = 8192
    free_scale: bool = True
    min_reported: float = 0.02
    unseen_share: float = 0.1
    deepest_shadow: float = 3.0


class IntensityFit(NamedTuple):
    """``values``: (k+1,) ``[L_a, L_1 .. L_k]``; ``weights``: (N,) final Tukey weights (0 for
    dropped or unknown pixels); ``scale``: robust residual sigma (ratio units); ``gain``: the
    fitted scale of the ratio (1 when it is fixed)."""

    values: Array
    weights: Array
    scale: float
    gain: float = 1.0


def _design(visibility: Sequence[npt.ArrayLike], mask: npt.NDArray[np.bool_]) -> Array:
    """Transposed design matrix (k+1, P): pixel-contiguous rows keep the products cheap."""
    rows = [np.ones(int(mask.sum()))]
    rows += [np.asarray(v)[mask].astype(np.float64) for v in visibility]
    return np.stack(rows)


def _normal_equations(at: Array, d: Array, w: Array) -> tuple[Array, Array]:
    """``A^T W A`` and ``A^T W d`` of a weighted fit; ``d`` (P,) or (P, C) for C targets."""
    atw = at * w
    return atw @ at.T, atw @ d


def _weighted_fit(at: Array, d: Array, w: Array, *, simplex: bool = True) -> Array:
    return simplex_qp(*_normal_equations(at, d, w), simplex=simplex)


def _shares(values: Array) -> tuple[Array, float]:
    """Scaled intensities as shares summing to 1, and their sum (all ambient if none)."""
    total = float(values.sum())
    if total <= 0.0:
        return np.eye(len(values))[0], 0.0
    return values / total, total


def tukey_weights(residual: Array, cutoff: float) -> Array:
    """Tukey's bisquare weights of ``residual``, zero beyond ``cutoff`` (``tukey_c`` robust
    sigmas)."""
    u = residual / cutoff
    return np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)


def bisquare(residual: Array, tukey_c: float) -> tuple[Array, float]:
    """Tukey weights and the robust sigma they are scaled by."""
    # MAD about zero: the ambient column already centres the residuals.
    scale = max(robust_sigma(residual), 1e-12)
    return tukey_weights(residual, tukey_c * scale), scale


def weighted_lstsq(design: Array, target: Array, weights: Array) -> Array:
    """The least squares of ``target`` (n,) by ``design`` (n, m), rows weighted."""
    root = np.sqrt(weights)
    solution = np.linalg.lstsq(design * root[:, None], target * root, rcond=None)[0]
    return cast("Array", solution)  # numpy's stubs lose the float64 of lstsq


def fit_pixels(delta: npt.ArrayLike, max_pixels: int | None) -> npt.NDArray[np.intp]:
    """Indices of the pixels a fit runs on: the finite ones of (N,) ``delta``, a regular
    subsample of at most ``max_pixels`` (all if None). Callers that build costly design
    columns can build them on these alone."""
    index = np.flatnonzero(np.isfinite(np.asarray(delta)))
    if max_pixels is not None and len(index) > max_pixels:
        index = index[:: -(-len(index) // max_pixels)]
    return index


def solve_intensities(
    visibility: Sequence[npt.ArrayLike],
    delta: npt.ArrayLike,
    *,
    config: IntensityConfig | None = None,
) -> IntensityFit:
    """Robust intensities of lights with (N,) maps ``visibility`` from the (N,) ratio map."""
    config = IntensityConfig() if config is None else config
    delta = np.asarray(delta, dtype=np.float64)
    weights = np.zeros(len(delta))
    index = fit_pixels(delta, config.max_pixels)
    if not len(index):
        return IntensityFit(np.eye(len(visibility) + 1)[0], weights, 0.0)
    valid = np.zeros(len(delta), dtype=bool)
    valid[index] = True
    at, d = _design(visibility, valid), delta[valid]
    w = np.ones(len(d))
    simplex = not config.free_scale
    values = _weighted_fit(at, d, w, simplex=simplex)
    scale = 0.0
    for _ in range(config.iterations):
        residual = d - values @ at
        # MAD about zero: the ambient column already centres the residuals.
        scale = max(robust_sigma(residual, upper_median=True), config.min_scale)
        w = tukey_weights(residual, config.tukey_c * scale)
        kept = w >= config.drop_weight
        if not kept.all():
            at, d, w, index = at[:, kept], d[kept], w[kept], index[kept]
        previous, values = values, _weighted_fit(at, d, w, simplex=simplex)
        if np.abs(values - previous).max() < config.tol:
            break
    weights[index] = w
    shares, gain = _shares(values)
    return IntensityFit(shares, weights, scale, gain if config.free_scale else 1.0)


def solve_channels(
    visibility: Sequence[npt.ArrayLike],
    delta_rgb: npt.ArrayLike,
    weights: npt.ArrayLike,
) -> Array:
    """Per-channel ``[L_a, L_1 .. L_k]`` (3, k+1) from an (N, 3) ratio map, with fixed (N,)
    robust ``weights`` (those of the grey fit), each channel's shares summing to 1 (each
    channel's scale fitted, as the grey fit's)."""
    delta_rgb = np.asarray(delta_rgb, dtype=np.float64)
    # Per channel: a reduction over a length-3 axis is slow in numpy.
    mask = np.asarray(weights) > 0
    for channel in delta_rgb.T:
        mask &= np.isfinite(channel)
    if not mask.any():
        return np.tile(np.eye(len(visibility) + 1)[0], (3, 1))
    at, w = _design(visibility, mask), np.asarray(weights, dtype=np.float64)[mask]
    # One normal matrix serves the three channels.
    hessian, linear = _normal_equations(at, delta_rgb[mask], w)
    fits = [simplex_qp(hessian, linear[:, ch], simplex=False) for ch in range(3)]
    return np.stack([_shares(values)[0] for values in fits])
