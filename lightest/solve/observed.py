"""Shadow maps corrected by the frame itself near their edges, for the fit of light positions.

The occluder mesh comes from one depth view, completed down to the plane, so its shadows run
a sample or more wide where the completion overfills an object's hidden back (behind a
sphere's lower half, where the camera cannot see the table) and where depth is noisy along
silhouettes. Selection hardly minds. The falloff fit of the lights' positions
(:mod:`lightest.solve.joint`) does: each pixel the mesh calls shadowed that the frame shows
lit is a large residual, and the fit trades position against them.

Near each map's shadow edge the lit or shadowed state of every light is therefore decided
anew per pixel: the combination whose modelled shading ``s (L_a + sum_i L_i g_i O_i)``, at
the frame's fitted intensities, is nearest the measured one. Pixels no combination explains
(samples a shadow edge cuts, shadows of nothing modelled) are left out.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.solve.intensities import solve_intensities
from lightest.stats import robust_sigma

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.solve.intensities import IntensityConfig

    Array = npt.NDArray[np.float64]


#: Most lights decided jointly: each pixel's table has 2^P states.
MAX_LIGHTS = 10
#: Table entries (states x lights x pixels) per chunk of pixels, which bounds the memory.
CHUNK_ENTRIES = 1 << 22


@dataclass(frozen=True)
class ObservedConfig:
    """Options of the observed maps the positions are fitted on.

    ``band``: samples either side of a map's shadow edge whose state is decided by the
    shading; ``outlier_sigmas``: residual (robust sigmas of the fit) beyond which such a
    pixel is left out. ``enabled``: off fits on the rendered maps as they are.
    """

    band: int = 2
    outlier_sigmas: float = 3.0
    enabled: bool = True


class ObservedMaps(NamedTuple):
    """``visibility`` (P, N): the maps with their edge pixels decided by the shading;
    ``excluded`` (N,): pixels no lit/shadowed combination explains."""

    visibility: Array
    excluded: npt.NDArray[np.bool_]


def observed_maps(
    maps: npt.ArrayLike,
    gains: npt.ArrayLike,
    shading: npt.ArrayLike,
    unsure: npt.NDArray[np.bool_],
    *,
    outlier_sigmas: float = 3.0,
    intensity: IntensityConfig | None = None,
) -> ObservedMaps:
    """Maps (P, N) in {0, 1} of P lights with the states in ``unsure`` (P, N) re-decided.

    ``gains`` (P, N): each light's unshadowed falloff; ``shading`` (N,): measured irradiance,
    NaN where unknown. The intensities and scale are fitted to the given maps first (robust,
    :func:`~lightest.solve.intensities.solve_intensities`); each pixel that is unsure for
    some light then takes, among the 2^P states that keep every sure light's state, the one
    whose modelled shading is nearest: a (2^P, pixels) residual table, no per-pixel loop.
    Raises ``ValueError`` for more than :data:`MAX_LIGHTS` lights.
    """
    maps = np.asarray(maps, dtype=np.float64)
    if len(maps) > MAX_LIGHTS:
        msg = f"at most {MAX_LIGHTS} lights are decided jointly, got {len(maps)}"
        raise ValueError(msg)
    gains = np.asarray(gains, dtype=np.float64)
    shading = np.asarray(shading, dtype=np.float64)
    columns = gains * maps
    fit = solve_intensities(list(columns), shading, config=intensity)
    ambient, lights, scale = fit.values[0], fit.values[1:], fit.gain
    pixels = np.flatnonzero(unsure.any(axis=0) & np.isfinite(shading))
    states = np.array(list(itertools.product((0.0, 1.0), repeat=len(maps))))
    best = np.empty(len(pixels), dtype=np.intp)
    residual = np.empty(len(pixels))
    size = max(1, CHUNK_ENTRIES // (len(states) * len(maps)))
    for start in range(0, len(pixels), size):
        chunk = slice(start, start + size)
        at = pixels[chunk]
        modelled = scale * (ambient + (states * lights) @ gains[:, at])
        cost = (modelled - shading[at]) ** 2
        keeps = (states[:, :, None] == maps[None, :, at]) | unsure[None, :, at]
        cost[~keeps.all(axis=1)] = np.inf
        best[chunk] = np.argmin(cost, axis=0)
        residual[chunk] = np.sqrt(cost[best[chunk], np.arange(len(at))])
    visibility = maps.copy()
    visibility[:, pixels] = states[best].T
    fitted = scale * (ambient + np.einsum("p,pn->n", lights, columns))
    sigma = robust_sigma(shading - fitted, ignore_nan=True)
    excluded = np.zeros(len(shading), dtype=bool)
    excluded[pixels[residual > outlier_sigmas * sigma]] = True
    return ObservedMaps(visibility, excluded)
