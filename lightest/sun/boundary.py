"""Shadow boundary points and their boundary vectors (Wehrwein et al., section 5.2, eq. 8).

The points are static, so each one's neighbourhood N_x (within a 3D radius r), which
neighbours lie on the same smooth surface (normals within the crease angle) and whether the
surface is curved there are found once; per frame only the labels change, and the boundary
vectors are (N, M) array sums.

Departures from the paper, all for attached shadows, the only ones that constrain the sun:
(1) the votes leave a band of dim sunlit points unlabeled (0 < n.L < about f (T - 1)), wider
than r on our objects, and sunlit labels begin only past it (n.L ~ 0.3, a 20 degree bias),
while shadow labels reach the true terminator n.L = 0. So boundary points are shadowed
points only, and their boundary set N*_x takes the unlabeled neighbours that are clearly
brighter as sunny too (``min_step``; unlabeled and as dim is shadow the votes missed).
(2) Only curved surfaces carry orthogonality information: on flat ground the normals on
both sides of a (cast) shadow edge are equal, so points whose normal turns less than
``min_turn_deg`` per r are no boundary points. (3) Each point keeps how its normal turns
towards the sunny side, which an attached boundary's turns towards the sun.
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
#: |B| in units of r at a point on an ideal straight edge through a uniform disc: half the
#: neighbours across, their centroid 4 r / (3 pi) away. Strengths are relative to it.
IDEAL_EDGE = 2.0 / (3.0 * math.pi)


@dataclass(frozen=True, kw_only=True)
class BoundaryConfig:
    """``radius``: r in metres (None: ``radius_spacings`` times the median point spacing);
    ``crease_deg``: Theta_crease; ``min_strength``: B0, with |B| relative to an ideal
    straight edge (1); ``min_turn_deg``: the median normal turn per r below which a surface
    counts as flat (the ground's depth noise gives about 2, our objects 13 and more);
    ``min_step``: the shading ratio from which an unlabeled neighbour counts as sunny."""

    radius: float | None = None
    radius_spacings: float = 3.0
    crease_deg: float = 45.0
    min_strength: float = 0.2
    min_turn_deg: float = 10.0
    min_step: float = 1.5


class Boundary(NamedTuple):
    """Boundary points of one frame: ``index`` (M,) into the scene points, ``vectors`` (M, 3)
    eq. 8's B (relative to an ideal edge) pointing to the sunny side, ``normals`` (M, 3),
    ``turns`` (M, 3) how the normal changes towards the sunny side (the mean normal of N*_x
    minus the point's): across an attached shadow boundary it turns towards the sun."""

    # The field shadows tuple.index, which nothing calls on a Boundary; renaming it would
    # change the interface.
    index: npt.NDArray[np.intp]  # type: ignore[assignment]
    vectors: npt.NDArray[np.float64]
    normals: npt.NDArray[np.float64]
    turns: npt.NDArray[np.float64]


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
        #: (N, M) neighbour indices, 0 where there is none (for gathers).
        self.safe = safe = np.where(self.valid, neighbours, 0)
        cosine = np.einsum("nk,nmk->nm", self.normals, self.normals[safe])
        self.same_surface = self.valid & (cosine > math.cos(math.radians(config.crease_deg)))
        self.offsets = (xyz[safe] - xyz[:, None, :]) / self.radius
        self.counts = np.maximum(self.valid.sum(axis=1), 1)
        #: (N,) whether the surface is curved at the point.
        self.curved = self._turn(cosine, distance) >= config.min_turn_deg

    def _turn(
        self, cosine: npt.NDArray[np.float64], distance: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """(N,) median angle (degrees) between a point's normal and its same-surface
        neighbours', per r of their distance; 0 without neighbours. The median, as ground
        beside an object has a few neighbours whose normals the object's edge smears."""
        with np.errstate(invalid="ignore", divide="ignore"):
            rate = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))) * self.radius / distance
        rate = np.where(self.same_surface, rate, np.nan)
        rate[~self.same_surface.any(axis=1), 0] = 0.0
        return np.nanmedian(rate, axis=1)

    def find(self, labels: npt.NDArray[np.int8], shading: npt.NDArray[np.float32]) -> Boundary:
        """Curved shadowed points whose |B| exceeds B0, given (N,) labels (+1 sunlit,
        -1 shadow, 0 unknown) and shading (luminance over the albedo proxy). N*_x: sunlit
        neighbours and unlabeled ones ``min_step`` times brighter (unlabeled ones as dim
        are shadow the votes missed)."""
        across = np.append(labels, np.int8(0))[self.neighbours]
        with np.errstate(invalid="ignore"):
            brighter = np.append(shading, np.nan)[self.neighbours] > (
                self.config.min_step * shading[:, None]
            )
        opposite = (across > 0) | ((across == 0) & brighter)
        opposite &= self.same_surface & (labels[:, None] < 0)
        members = opposite.sum(axis=1)
        weights = opposite.astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            centroid = np.einsum("nm,nmk->nk", weights, self.offsets) / members[:, None]
        # c_sign is +1 (x is shadowed): B points to the sunny side.
        vectors = (members / (self.counts * IDEAL_EDGE))[:, None] * centroid
        strength = np.linalg.norm(vectors, axis=1)
        keep = self.curved & (members > 0) & (strength > self.config.min_strength)
        index = np.flatnonzero(keep)
        across_normals = np.einsum("nm,nmk->nk", weights[index], self.normals[self.safe[index]])
        turns = across_normals / members[index, None] - self.normals[index]
        return Boundary(index, vectors[index], self.normals[index], turns)
