"""Where lights are looked for, and the unshadowed falloff of a point light on the plane."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Samples per block of the falloff, whose temporaries stay in cache (1.4x faster than all
#: at once).
FALLOFF_BLOCK = 16384


@dataclass(frozen=True)
class LightSpace:
    """The space lights are searched in: more than ``min_height`` (m) above the plane
    ``normal . x + offset = 0``, within ``reach`` (m) of its ``centre`` (on the plane)."""

    normal: Array
    offset: float
    centre: Array
    reach: float
    min_height: float

    def contains(self, positions: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Which (K, 3) positions lie in the space."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        above = positions @ self.normal + self.offset > self.min_height
        return above & (np.linalg.norm(positions - self.centre, axis=1) <= self.reach)


class PlaneFalloff:
    """(K, N) unshadowed cosine / r² irradiance of (K, 3) unit lights on the plane's (N, 3)
    ``points``, over that at the space's centre, on the samples ``pixels`` (all if None):
    the intensities are shares at the centre, as the lights' falloff varies the shares
    across the plane (0 for a light outside ``space``).

    On the plane ``n . (x - p)`` is the light's height ``h`` for every point p, so the
    factor is ``h / r³`` and, over the centre's, ``(r_c / r)³``.
    """

    def __init__(self, points: npt.ArrayLike, space: LightSpace) -> None:
        self.points = np.asarray(points, dtype=np.float64)
        self.space = space
        self._norms = np.einsum("ni,ni->n", self.points, self.points)

    def __call__(
        self, positions: npt.ArrayLike, pixels: npt.NDArray[np.intp] | None = None
    ) -> Array:
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        points, norms = self.points, self._norms
        if pixels is not None:
            points, norms = points[pixels], norms[pixels]
        squares = np.einsum("ki,ki->k", positions, positions)[:, None]
        r2_centre = np.sum((positions - self.space.centre) ** 2, axis=1)[:, None]
        factor = np.empty((len(positions), len(points)))
        # By blocks of samples, in place: K x N temporaries cost more than the arithmetic.
        for start in range(0, len(points), FALLOFF_BLOCK):
            block = slice(start, start + FALLOFF_BLOCK)
            r2 = squares - 2.0 * positions @ points[block].T
            r2 += norms[block]
            ratio = np.divide(r2_centre, np.maximum(r2, 1e-12, out=r2), out=r2)
            np.sqrt(ratio, out=factor[:, block])
            factor[:, block] *= ratio
        factor[~self.space.contains(positions)] = 0.0
        return factor
