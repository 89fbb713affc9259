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

Each boundary point also gets a weight in [0, 1], how well it is observed as an *attached*
boundary. A shadow cast onto a curved object (a low sun's long shadows) passes every test
above, and its normals lie on a cone about a direction orthogonal to the sun, so a few of
them outvote the true terminator, or stand in for it where the camera cannot see it (the
sun behind the camera puts it on the silhouettes). Two observations tell them apart:
(a) twins: the sun lights every surface with the same normal alike, bar cast shadows, so
the points elsewhere whose normals are within ``twin_deg`` of a terminator point's are at
their terminator too, dark or barely lit, while a cast-shadowed point's twins are mostly in
the sun; the weight falls as the share of sunny twins grows from ``twin_lit_ok`` to
``twin_lit_max``. (b) The brightness step: at a terminator n.L starts at 0 on the sunny
side, so a sunny neighbour y of x is brighter than x by at most k n_y.L <= k |n_y - n_x|
relative to x (k the frame's sun-to-sky ratio), while across a cast edge it jumps to the
full k n_y.L at once; the weight falls as the step grows from ``step_ok`` to ``step_max``
times that bound. Both times |B| up to an ideal edge: a boundary seen on a few neighbours
only is less certain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.sun.labels import ScenePoints

#: Neighbours kept per point: a disc of radius 3 spacings holds about 28.
MAX_NEIGHBOURS = 48
#: |B| in units of r at a point on an ideal straight edge through a uniform disc: half the
#: neighbours across, their centroid 4 r / (3 pi) away. Strengths are relative to it.
IDEAL_EDGE = 2.0 / (3.0 * math.pi)
#: Twins looked at per point, the nearest normals first: a share of sunny ones needs no
#: more, and the ground's thousands of equal normals would make an (N, N) table dense.
MAX_TWINS = 256


@dataclass(frozen=True, kw_only=True)
class BoundaryConfig:
    """``radius``: r in metres (None: ``radius_spacings`` times the median point spacing);
    ``crease_deg``: Theta_crease; ``min_strength``: B0, with |B| relative to an ideal
    straight edge (1); ``min_turn_deg``: the median normal turn per r below which a surface
    counts as flat (the ground's depth noise gives about 2, our objects 13 and more);
    ``min_step``: the shading ratio from which an unlabeled neighbour counts as sunny;
    the rest set the weights (module docstring)."""

    radius: float | None = None
    radius_spacings: float = 3.0
    crease_deg: float = 45.0
    min_strength: float = 0.2
    min_turn_deg: float = 10.0
    min_step: float = 1.5
    #: Twins: points beyond ``twin_spacings`` r with normals within ``twin_deg``; the share
    #: of them sunny up to which a point counts as attached (weight 1) and from which as
    #: cast (0). Attached points of the tuned recordings: 0.33-0.44 at the 90th percentile;
    #: cast ones 0.95 and more at the median.
    twin_deg: float = 10.0
    twin_spacings: float = 2.0
    twin_lit_ok: float = 0.5
    twin_lit_max: float = 0.9
    #: The step across the boundary over the most a terminator allows: attached points of
    #: the tuned recordings reach 1.25 at the 95th percentile.
    step_ok: float = 1.25
    step_max: float = 2.0
    #: Quantile of the curved sunlit points' shading whose ratio to the shadowed points'
    #: median gives 1 + k (some curved point faces the sun nearly squarely).
    sun_quantile: float = 0.95


class Boundary(NamedTuple):
    """Boundary points of one frame: ``index`` (M,) into the scene points, ``vectors`` (M, 3)
    eq. 8's B (relative to an ideal edge) pointing to the sunny side, ``normals`` (M, 3),
    ``turns`` (M, 3) how the normal changes towards the sunny side (the mean normal of N*_x
    minus the point's): across an attached shadow boundary it turns towards the sun;
    ``weights`` (M,) in [0, 1], how well each is observed as an attached boundary."""

    # The field shadows tuple.index, which nothing calls on a Boundary; renaming it would
    # change the interface.
    index: npt.NDArray[np.intp]  # type: ignore[assignment]
    vectors: npt.NDArray[np.float64]
    normals: npt.NDArray[np.float64]
    turns: npt.NDArray[np.float64]
    weights: npt.NDArray[np.float64]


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
        self.twins = self._twins(xyz)

    def _twins(self, xyz: npt.NDArray[np.float64]) -> sparse.csr_array:
        """(N, N) 0/1 twins: for each curved point, the points beyond ``twin_spacings`` r
        among its :data:`MAX_TWINS` nearest normals within ``twin_deg`` (flat points, never
        boundary points, have none)."""
        n = len(xyz)
        rows = np.flatnonzero(self.curved)
        chord = 2.0 * math.sin(math.radians(self.config.twin_deg) / 2.0)
        k = min(MAX_TWINS, max(n, 1))
        distance, cols = cKDTree(self.normals).query(
            self.normals[rows], k=k, distance_upper_bound=chord
        )
        distance, cols = distance.reshape(len(rows), k), cols.reshape(len(rows), k)
        owner = np.repeat(rows[:, None], k, axis=1)
        safe = np.where(np.isfinite(distance), cols, 0)
        apart = np.linalg.norm(xyz[safe] - xyz[owner], axis=2)
        keep = np.isfinite(distance) & (apart > self.config.twin_spacings * self.radius)
        ones = np.ones(int(keep.sum()))
        return sparse.csr_array((ones, (owner[keep], cols[keep])), shape=(n, n))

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
        quality = self._weights(index, opposite[index], labels, shading)
        quality *= np.minimum(strength[index], 1.0)
        return Boundary(index, vectors[index], self.normals[index], turns, quality)

    def _weights(
        self,
        index: npt.NDArray[np.intp],
        opposite: npt.NDArray[np.bool_],
        labels: npt.NDArray[np.int8],
        shading: npt.NDArray[np.float32],
    ) -> npt.NDArray[np.float64]:
        """(M,) twin and step weights (module docstring) of the boundary points ``index``
        (shadowed, so the frame has a shadow level) and their (M, K) ``opposite``
        neighbours. A point with under 3 twins keeps a twin weight of 1, and without a
        curved sunlit point (no k) the step weight is 1."""
        config = self.config
        if len(index) == 0:
            return np.zeros(0)
        shadowed = shading[labels < 0]
        dark = float(np.median(shadowed[np.isfinite(shadowed)]))
        with np.errstate(invalid="ignore"):
            sunny = (labels > 0) | ((labels == 0) & (shading > config.min_step * dark))
        twins = self.twins[index]
        total = twins.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            share = (twins @ sunny.astype(np.float64)) / total
        weight = np.where(total >= 3, _ramp(share, config.twin_lit_ok, config.twin_lit_max), 1.0)
        lit = shading[(labels > 0) & self.curved]
        lit = lit[np.isfinite(lit)]
        if len(lit) == 0:
            return weight
        k = float(np.quantile(lit, config.sun_quantile)) / dark - 1.0
        members = opposite.sum(axis=1)
        across = np.where(opposite, shading[self.safe[index]], 0.0)
        apart = np.linalg.norm(self.normals[self.safe[index]] - self.normals[index, None], axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            step = across.sum(axis=1) / members / shading[index] - 1.0
            excess = step / (k * np.where(opposite, apart, 0.0).sum(axis=1) / members)
        return weight * _ramp(excess, config.step_ok, config.step_max)


def _ramp(value: npt.NDArray[np.float64], ok: float, worst: float) -> npt.NDArray[np.float64]:
    """1 up to ``ok``, falling linearly to 0 at ``worst`` and beyond (NaN: 0)."""
    return np.nan_to_num(np.clip((worst - value) / (worst - ok), 0.0, 1.0), nan=0.0)
