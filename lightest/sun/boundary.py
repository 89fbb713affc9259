"""Shadow boundary points and their boundary vectors (Wehrwein et al., section 5.2, eq. 8).

The points are static, so each one's neighbourhood N_x (within a 3D radius r) and which
neighbours lie on the same smooth surface (normals within the crease angle) are found once;
per frame only the labels change, and the boundary vectors are (N, M) array sums.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.sun.labels import ScenePoints

#: Neighbours kept per point: a disc of radius 3 spacings holds about 28.
MAX_NEIGHBOURS = 48


@dataclass(frozen=True, kw_only=True)
class BoundaryConfig:
    """``radius``: r in metres (None: ``radius_spacings`` times the median point spacing);
    ``crease_deg``: Theta_crease; ``min_strength``: B0, with B measured in units of r."""

    radius: float | None = None
    radius_spacings: float = 3.0
    crease_deg: float = 45.0
    min_strength: float = 0.2


class Boundary(NamedTuple):
    """Boundary points of one frame: ``index`` (M,) into the scene points, ``vectors`` (M, 3)
    eq. 8's B (units of r) pointing to the sunny side, ``normals`` (M, 3)."""

    index: npt.NDArray[np.intp]
    vectors: npt.NDArray[np.float64]
    normals: npt.NDArray[np.float64]


class BoundaryFinder:
    """The static neighbourhoods of ``points``; :meth:`find` takes one frame's labels."""

    def __init__(self, points: ScenePoints, *, config: BoundaryConfig | None = None) -> None:
        self.config = config = config or BoundaryConfig()
        xyz = points.points
        self.normals = points.normals
        n = len(xyz)
        tree = cKDTree(xyz)
        if config.radius is None:
            spacing, _ = tree.query(xyz, k=2) if n > 1 else (np.ones((n, 2)), None)
            self.radius = config.radius_spacings * float(np.median(spacing[:, 1]))
        else:
            self.radius = config.radius
        k = min(MAX_NEIGHBOURS + 1, max(n, 1))
        distance, neighbours = tree.query(xyz, k=k, distance_upper_bound=self.radius)
        distance, neighbours = distance.reshape(n, k)[:, 1:], neighbours.reshape(n, k)[:, 1:]
        #: (N, M) neighbour indices, n where there is none.
        self.neighbours = neighbours
        self.valid = np.isfinite(distance)
        safe = np.where(self.valid, neighbours, 0)
        cosine = np.einsum("nk,nmk->nm", self.normals, self.normals[safe])
        self.same_surface = self.valid & (cosine > math.cos(math.radians(config.crease_deg)))
        self.offsets = (xyz[safe] - xyz[:, None, :]) / self.radius
        self.counts = np.maximum(self.valid.sum(axis=1), 1)

    def find(self, labels: npt.NDArray[np.int8]) -> Boundary:
        """Points whose |B| exceeds B0, given (N,) labels (+1 sunlit, -1 shadow, 0 unknown)."""
        padded = np.append(labels, np.int8(0))
        opposite = self.same_surface & (padded[self.neighbours] == -labels[:, None])
        opposite &= labels[:, None] != 0
        members = opposite.sum(axis=1)
        total = np.einsum("nm,nmk->nk", opposite.astype(np.float64), self.offsets)
        with np.errstate(invalid="ignore", divide="ignore"):
            centroid = total / members[:, None]
        # c_sign: -1 for a sunlit point, +1 for a shadowed one: B points to the sunny side.
        vectors = (-labels * members / self.counts)[:, None] * centroid
        strength = np.linalg.norm(vectors, axis=1)
        index = np.flatnonzero((members > 0) & (strength > self.config.min_strength))
        return Boundary(index, vectors[index], self.normals[index])
