"""Every light's position fitted at once to the falloff of the measured shading.

A shadow pins its light's direction from the occluder but hardly its distance. The measured
shading ``s (L_a + sum_i L_i g_i O_i)`` fixes the whole position: each light's cosine / r³
falloff ``g_i`` varies over the plane with where the light is, and its shadow ``O_i`` tells
its share from the others'.

Fitted one light at a time beside the others' current positions, each fit takes up the
others' errors (docs/tuning.md), so the 3K coordinates are fitted together:
Levenberg-Marquardt with the K + 1 linear unknowns projected out of the Jacobian (variable
projection), Tukey's bisquare weights so that pixels the maps get wrong do not pull, and a
prior that holds each light's direction near the one its shadows gave. The maps are held
fixed during a fit (a light moving a few centimetres moves its shadow by less than a
sample); the caller renders them at the new positions and fits again.

A light that holds still is fitted again whenever another light changes, on shading that
the other's map, still catching up with it, gets wrong; fitted from scratch each time it
follows those errors by tens of centimetres (its distance is all but unobserved then). So
a fit can take a Gaussian prior on each position (:class:`Prior`): where an earlier fit put
the light and the Fisher information that fit had (:attr:`JointFit.information`); the
caller accumulates it frame by frame, a Kalman filter of a static position, so that a light
long still moves little, and only as far as the shading observes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.solve.intensities import TUKEY_C, bisquare, fit_pixels, weighted_lstsq

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    import numpy.typing as npt

    Array = npt.NDArray[np.float64]
    #: Unshadowed irradiance (K, n) of (K, 3) lights on the given pixel indices.
    Falloff = Callable[[Array, npt.NDArray[np.intp] | None], Array]

#: Levenberg-Marquardt damping: first value, and the range it is kept in.
DAMPING = 1e-3
MIN_DAMPING = 1e-7
MAX_DAMPING = 1e6
#: Fewest pixels per unknown the fit runs on.
MIN_PIXELS_PER_UNKNOWN = 10


@dataclass(frozen=True)
class JointConfig:
    """Options of the joint position fit.

    ``passes``: fits, each on maps rendered at the last one's positions (the shadows move
    with the lights); ``iterations``: damped Gauss-Newton steps per fit at
    most; ``tukey_c``: in robust sigmas; ``max_pixels``: regular subsample the fit runs on;
    ``min_share``: lights with a smaller share keep their positions (their falloff fixes
    nothing); ``derivative_step`` (m): of the numerical Jacobian; ``tol`` (m): a step that
    moves no light farther ends a fit, ``pass_tol`` (m): a pass that moves none farther
    ends the passes. ``decide_pixels``: the maps' edge states are decided and the shares
    fitted on a regular subsample of this many pixels, which the fit then runs on, several
    times cheaper (None: on every pixel, the fit on its own ``max_pixels``).
    ``direction_sigma_deg``: sigma of the prior that holds each light's direction from the
    scene centre to the one its shadows gave (None: no prior): shadows pin directions better
    than the falloff of a weak, far light does. ``priors``: a settled light is held where the
    fits since its shadows placed it put it, by what they observed (:class:`Prior`; under a
    budget, where searches run across directions only, a settled light its shadows move
    across its ray keeps what they observed of its distance, see docs/tuning.md).
    ``min_distance`` (m): a step that would put a light nearer the scene centre is
    refused: a light that near is inside the scene, where the falloff's 1 / r³ lets a
    faint light's map explain any shading the others' leave (one the selection kept was
    fitted to 2 cm of the table's centre).
    ``enabled``: off keeps the positions of the selection.
    """

    passes: int = 3
    iterations: int = 25
    tukey_c: float = TUKEY_C
    max_pixels: int | None = 16384
    min_share: float = 0.03
    derivative_step: float = 1e-4
    tol: float = 2e-4
    pass_tol: float = 2e-4
    decide_pixels: int | None = None
    direction_sigma_deg: float | None = 0.5
    priors: bool = True
    min_distance: float = 0.3
    enabled: bool = True


class _Model:
    """The design columns ``g_i O_i`` and their derivatives over the fit's pixels."""

    def __init__(
        self, falloff: Falloff, maps: Array, pixels: npt.NDArray[np.intp], step: float
    ) -> None:
        self.falloff = falloff
        self.maps = maps
        self.pixels = pixels
        self.offsets = np.vstack([np.zeros(3), step * np.eye(3)])
        self.step = step

    def at(self, positions: Array) -> tuple[Array, Array]:
        """Design (n, K + 1) with the ambient column first, and (K, 3, n) derivatives of
        each light's column by its coordinates (forward differences)."""
        k = len(positions)
        probes = (positions[:, None, :] + self.offsets[None]).reshape(-1, 3)
        columns = self.falloff(probes, self.pixels).reshape(k, 4, -1) * self.maps[:, None]
        design = np.column_stack([np.ones(columns.shape[2]), columns[:, 0].T])
        slopes = (columns[:, 1:] - columns[:, :1]) / self.step
        return design, slopes


class Prior(NamedTuple):
    """Where earlier fits put a light, ``position`` (3,), and their Fisher information
    ``information`` (3, 3) about it (per squared metre, in units of the residual's robust
    sigma)."""

    position: Array
    information: Array


class JointFit(NamedTuple):
    """The fitted ``positions`` (K, 3) and the shading's Fisher information (K, 3, 3) about
    each at them, the other unknowns marginalised (zero for lights not free or not fitted)."""

    positions: Array
    information: Array


def _lateral(anchors: Array, centre: Array, sigma_deg: float) -> Array:
    """(K, 3, 3) projections off each anchor's direction from ``centre``, over the lateral
    sigma there: the prior's residual of a light at P is ``R (P - anchor)``."""
    radial = anchors - centre
    distance = np.linalg.norm(radial, axis=1)
    unit = radial / distance[:, None]
    off = np.eye(3)[None] - unit[:, :, None] * unit[:, None, :]
    return off / (np.radians(sigma_deg) * distance)[:, None, None]


def fit_positions(
    falloff: Falloff,
    positions: npt.ArrayLike,
    maps: npt.ArrayLike,
    shading: npt.ArrayLike,
    free: npt.ArrayLike,
    *,
    anchors: npt.ArrayLike | None = None,
    centre: npt.ArrayLike | None = None,
    priors: Sequence[Prior | None] | None = None,
    config: JointConfig | None = None,
) -> JointFit:
    """The positions of K lights whose (K, N) ``maps`` best explain the (N,) ``shading``
    (NaN: left out) through the model ``s (L_a + sum_i L_i g_i O_i)``; the lights not
    ``free`` (K,) stay where they are. ``falloff``: ``g`` of (K, 3) positions on pixel
    indices, (K, n). With ``config.direction_sigma_deg``, each light's direction from
    ``centre`` (default the origin) is held to that of its ``anchors`` (K, 3; default the
    start) by a Gaussian prior: the shadows found that direction. ``priors`` (K; None for
    none) hold positions where earlier fits put them (:class:`Prior`). No light is moved
    within ``config.min_distance`` of ``centre``."""
    config = JointConfig() if config is None else config
    positions = np.array(positions, dtype=np.float64).reshape(-1, 3)
    movable = np.flatnonzero(np.asarray(free, dtype=bool))
    pixels = fit_pixels(shading, config.max_pixels)
    unknowns = 3 * len(movable) + len(positions) + 1
    information = np.zeros((len(positions), 3, 3))
    if not len(movable) or len(pixels) < MIN_PIXELS_PER_UNKNOWN * unknowns:
        return JointFit(positions, information)
    target = np.asarray(shading, dtype=np.float64)[pixels]
    model = _Model(falloff, np.asarray(maps, np.float64)[:, pixels], pixels, config.derivative_step)
    anchors = positions.copy() if anchors is None else np.asarray(anchors, np.float64)
    origin = np.zeros(3) if centre is None else np.asarray(centre, np.float64)
    prior = None
    if config.direction_sigma_deg is not None:
        prior = _lateral(anchors[movable], origin, config.direction_sigma_deg)

    held = [(j, x) for j, k in enumerate(movable) if priors and (x := priors[int(k)]) is not None]

    def cost(positions: Array, residual: Array, weights: Array, scale: float) -> float:
        data = float(weights @ residual**2) / scale**2
        for j, earlier in held:
            off = positions[movable[j]] - earlier.position
            data += float(off @ earlier.information @ off)
        if prior is None:
            return data
        off = np.einsum("kij,kj->ki", prior, positions[movable] - anchors[movable])
        return data + float(np.sum(off**2))

    design, slopes = model.at(positions)
    values = weighted_lstsq(design, target, np.ones(len(target)))
    damping = DAMPING
    for _ in range(config.iterations):
        weights, scale = bisquare(target - design @ values, config.tukey_c)
        values = weighted_lstsq(design, target, weights)
        residual = target - design @ values
        current = cost(positions, residual, weights, scale)
        # d(design @ values)/d(coordinates), the linear unknowns projected out.
        root = np.sqrt(weights)[:, None]
        jacobian = np.concatenate([values[k + 1] * slopes[k] for k in movable]).T * root
        basis = np.linalg.qr(design * root)[0]
        jacobian -= basis @ (basis.T @ jacobian)
        hessian = jacobian.T @ jacobian / scale**2
        for j in range(len(movable)):  # what the shading alone says about each light
            block = slice(3 * j, 3 * j + 3)
            information[movable[j]] = hessian[block, block]
        gradient = jacobian.T @ (residual * root[:, 0]) / scale**2
        for j, earlier in held:
            block = slice(3 * j, 3 * j + 3)
            hessian[block, block] += earlier.information
            gradient[block] -= earlier.information @ (positions[movable[j]] - earlier.position)
        if prior is not None:
            for j, projection in enumerate(prior):
                block = slice(3 * j, 3 * j + 3)
                hessian[block, block] += projection.T @ projection
                k = movable[j]
                gradient[block] -= projection.T @ (projection @ (positions[k] - anchors[k]))
        while damping <= MAX_DAMPING:
            step = np.linalg.solve(hessian + damping * np.diag(np.diag(hessian) + 1e-12), gradient)
            trial = positions.copy()
            trial[movable] += step.reshape(-1, 3)
            if (np.linalg.norm(trial[movable] - origin, axis=1) < config.min_distance).any():
                damping *= 4.0  # a shorter step stays out of the scene
                continue
            trial_design, trial_slopes = model.at(trial)
            trial_values = weighted_lstsq(trial_design, target, weights)
            trial_residual = target - trial_design @ trial_values
            if cost(trial, trial_residual, weights, scale) < current:
                positions, design, slopes, values = trial, trial_design, trial_slopes, trial_values
                damping = max(damping / 3.0, MIN_DAMPING)
                break
            damping *= 4.0
        else:
            break
        if np.abs(step).max() < config.tol:
            break
    return JointFit(positions, information)
