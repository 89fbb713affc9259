"""The main plane of a static scene, found once per recording (Jiddi et al., section 3.1).

Normals are grouped by region growing on the pixel grid (neighbours whose normals deviate by
at most 3 degrees and whose points lie on each other's tangent plane), a RANSAC plane is fitted
to each large cluster, and the cluster with the most inliers gives the main plane. Tolerances
follow the R200 depth noise, whose sigma grows with z squared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import cv2
import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from lightest.geometry.errors import GeometryError
from lightest.geometry.points import block_mean, organized_normals, organized_points
from lightest.interfaces import Extrinsics
from lightest.stats import robust_sigma

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.interfaces import Intrinsics

#: R200 depth noise: sigma ~= NOISE_COEFFICIENT * z**2 metres (z in metres).
NOISE_COEFFICIENT = 0.003


def plane_axes(normal: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes x, y on the plane of unit ``normal``, with x cross y = normal: x is the camera
    x projected onto the plane (the camera y for a plane seen edge-on along x)."""
    x = np.array([1.0, 0.0, 0.0]) - normal[0] * normal
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - normal[1] * normal
    x /= np.linalg.norm(x)
    return x, np.cross(normal, x)


@dataclass(frozen=True)
class Plane:
    """A plane ``normal . x + offset = 0`` in the color camera optical frame (metres).

    ``normal`` is unit length and points to the camera side (so ``offset`` > 0);
    ``inliers`` is the (H, W) bool mask of color pixels on the plane; ``centroid`` the mean
    of their points; ``noise`` the fitted depth-noise coefficient (sigma = noise * z**2).
    """

    normal: npt.NDArray[np.float64]
    offset: float
    inliers: npt.NDArray[np.bool_]
    centroid: npt.NDArray[np.float64]
    noise: float = NOISE_COEFFICIENT

    def __post_init__(self) -> None:
        for name in ("normal", "centroid"):
            value = np.array(getattr(self, name), dtype=np.float64).reshape(3)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "offset", float(self.offset))

    @property
    def frame(self) -> Extrinsics:
        """Plane frame to camera: origin the centroid, z the normal, x the camera x on the plane."""
        return Extrinsics(np.column_stack([*plane_axes(self.normal), self.normal]), self.centroid)

    def signed_distance(self, points: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
        """Distance (...,) in metres of (..., 3) points, positive on the camera side."""
        return np.asarray(points, dtype=np.float64) @ self.normal + self.offset


@dataclass(frozen=True)
class SceneGeometry:
    """Static geometry of a recording, all (H, W[, 3]) arrays on the color pixel grid.

    ``occluders``: pixels of objects above the plane (inside its extent); ``background``:
    every pixel neither plane nor occluder. ``points``/``normals``: float32, NaN if unknown.
    """

    plane: Plane
    occluders: npt.NDArray[np.bool_]
    background: npt.NDArray[np.bool_]
    points: npt.NDArray[np.float32]
    normals: npt.NDArray[np.float32]
    intrinsics: Intrinsics


def scene_geometry(
    depth: npt.NDArray[np.floating],
    intrinsics: Intrinsics,
    *,
    max_angle: float = 3.0,
    noise: float = NOISE_COEFFICIENT,
    sigmas: float = 3.0,
    min_plane_fraction: float = 0.05,
    max_fill: int = 12,
    rng: np.random.Generator | int | None = 0,
) -> SceneGeometry:
    """Main plane, occluder and background masks of an (H, W) depth registered to color.

    ``depth``: metres (0/NaN invalid), ideally the median of several frames. ``max_angle``:
    region-growing normal deviation in degrees. ``noise``: prior sigma/z**2 of the depth.
    ``sigmas``: inlier tolerance in noise sigmas. ``min_plane_fraction``: fewest plane
    pixels accepted, as a fraction of the image. Holes up to ``max_fill`` pixels from valid
    depth take the class of the nearest valid pixel. Raises :class:`GeometryError`.
    """
    rng = np.random.default_rng(rng)
    points = organized_points(depth, intrinsics)
    valid = np.all(np.isfinite(points), axis=2)
    if valid.sum() < 3:
        msg = "no valid depth in the reference frames"
        raise GeometryError(msg)
    factor = max(1, intrinsics.width // 160)
    coarse = block_mean(points, factor)
    coarse_normals = organized_normals(coarse)
    plane = detect_plane(
        points,
        coarse,
        coarse_normals,
        max_angle=max_angle,
        noise=noise,
        sigmas=sigmas,
        min_plane_fraction=min_plane_fraction,
        rng=rng,
    )
    normals = cv2.resize(
        coarse_normals,
        (coarse.shape[1] * factor, coarse.shape[0] * factor),
        interpolation=cv2.INTER_NEAREST,
    )
    full_normals = np.full_like(points, np.nan)
    full_normals[: normals.shape[0], : normals.shape[1]] = normals
    inliers = _coherent(plane.inliers, full_normals, plane.normal)
    _check_size(inliers, min_plane_fraction)
    distance = plane.signed_distance(points)
    tolerance = _tolerance(points[..., 2], plane.noise, sigmas)
    above = valid & (distance > tolerance)
    # The extent comes from the solid part of the plane: stray inliers would inflate the hull.
    opened = cv2.morphologyEx(inliers.astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    core = opened.astype(bool) & valid
    if not core.any():
        core = inliers & valid
    # The hull of a region is the hull of its boundary pixels: far fewer points.
    eroded = cv2.erode(core.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    above[above] = _inside_extent(points[above], points[core & ~eroded], plane)
    solid = cv2.morphologyEx(above.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    # Noise beyond the tolerance leaves pinholes in the plane: close them (not occluders).
    closed = cv2.morphologyEx(inliers.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    inliers = closed.astype(bool) & ~(solid > 0)
    labels = np.where(inliers, 1, np.where(solid > 0, 2, 0)).astype(np.uint8)
    labels = _fill_holes(labels, valid, max_fill)
    inliers = labels == 1
    centroid = points[inliers & valid].mean(axis=0, dtype=np.float64)
    plane = Plane(plane.normal, plane.offset, inliers, centroid, plane.noise)
    return SceneGeometry(
        plane=plane,
        occluders=labels == 2,
        background=labels == 0,
        points=points,
        normals=full_normals,
        intrinsics=intrinsics,
    )


def detect_plane(
    points: npt.NDArray[np.float32],
    coarse: npt.NDArray[np.float32],
    coarse_normals: npt.NDArray[np.float32],
    *,
    max_angle: float = 3.0,
    noise: float = NOISE_COEFFICIENT,
    sigmas: float = 3.0,
    min_plane_fraction: float = 0.05,
    max_clusters: int = 6,
    rng: np.random.Generator,
) -> Plane:
    """The main plane: RANSAC on each large normal cluster, the most inliers wins.

    ``points``: (H, W, 3) full resolution; ``coarse``/``coarse_normals``: the block-averaged
    grid the clusters are grown on. The winner is refined on the full-resolution points,
    re-estimating the noise coefficient from its residuals.
    """
    labels = grow_regions(coarse, coarse_normals, max_angle=max_angle, noise=noise)
    flat_labels = labels.ravel()
    sizes = np.bincount(flat_labels[flat_labels >= 0])
    min_cluster = max(30, int(0.01 * np.count_nonzero(flat_labels >= 0)))
    candidates = [c for c in np.argsort(sizes)[::-1][:max_clusters] if sizes[c] >= min_cluster]
    flat_coarse = coarse.reshape(-1, 3)
    best: tuple[int, npt.NDArray[np.float64], float] | None = None
    for cluster in candidates:
        cluster_points = flat_coarse[flat_labels == cluster].astype(np.float64)
        normal, offset = ransac_plane(cluster_points, noise=noise, sigmas=sigmas, rng=rng)
        residual = np.abs(cluster_points @ normal + offset)
        count = int(np.count_nonzero(residual <= _tolerance(cluster_points[:, 2], noise, sigmas)))
        if best is None or count > best[0]:
            best = (count, normal, offset)
    if best is None:
        msg = "no planar surface found in the depth (too few valid points with smooth normals)"
        raise GeometryError(msg)
    normal, offset, inliers, noise = _refine(points, best[1], best[2], noise, sigmas, rng)
    _check_size(inliers, min_plane_fraction)
    centroid = points[inliers].mean(axis=0, dtype=np.float64)
    return Plane(normal, offset, inliers, centroid, noise)


def grow_regions(
    points: npt.NDArray[np.float32],
    normals: npt.NDArray[np.float32],
    *,
    max_angle: float = 3.0,
    noise: float = NOISE_COEFFICIENT,
) -> npt.NDArray[np.int32]:
    """Cluster labels (H, W) int32 of similarly oriented smooth surfaces, -1 where invalid.

    Region growing as connected components of the 4-neighbour graph whose edges join pixels
    with normals within ``max_angle`` degrees and points within a few noise sigmas of each
    other's tangent plane (so parallel surfaces at different heights stay apart).
    """
    h, w = normals.shape[:2]
    valid = np.all(np.isfinite(normals), axis=2) & np.all(np.isfinite(points), axis=2)
    index = np.arange(h * w).reshape(h, w)
    cos_max = math.cos(math.radians(max_angle))
    rows, cols = [], []
    for sl_a, sl_b in (
        ((slice(None), slice(0, -1)), (slice(None), slice(1, None))),
        ((slice(0, -1), slice(None)), (slice(1, None), slice(None))),
    ):
        na, nb = normals[sl_a], normals[sl_b]
        pa, pb = points[sl_a], points[sl_b]
        with np.errstate(invalid="ignore"):
            aligned = np.sum(na * nb, axis=2) >= cos_max
            step = np.abs(np.sum(na * (pb - pa), axis=2))
            near = step <= 4.0 * noise * pa[..., 2] ** 2
        keep = valid[sl_a] & valid[sl_b] & aligned & near
        rows.append(index[sl_a][keep])
        cols.append(index[sl_b][keep])
    row, col = np.concatenate(rows), np.concatenate(cols)
    graph = sparse.coo_matrix((np.ones(row.size, dtype=np.int8), (row, col)), shape=(h * w,) * 2)
    _, labels = csgraph.connected_components(graph, directed=False)
    labels = labels.astype(np.int32).reshape(h, w)
    labels[~valid] = -1
    return labels


def ransac_plane(
    points: npt.NDArray[np.float64],
    *,
    noise: float = NOISE_COEFFICIENT,
    sigmas: float = 3.0,
    hypotheses: int = 256,
    max_score_points: int = 2000,
    rng: np.random.Generator,
) -> tuple[npt.NDArray[np.float64], float]:
    """Best (unit normal, offset) for (N, 3) points: all hypotheses scored at once.

    Each hypothesis is a plane through three random points; it scores the points of a random
    subset within the noise tolerance; the best is refitted by least squares to its inliers.
    """
    if len(points) < 3:
        msg = "a plane needs at least three points"
        raise GeometryError(msg)
    triplets = rng.integers(0, len(points), size=(hypotheses, 3))
    p0, p1, p2 = (points[triplets[:, i]] for i in range(3))
    normals = np.cross(p1 - p0, p2 - p0)
    norm = np.linalg.norm(normals, axis=1)
    good = norm > 1e-12
    if not good.any():
        msg = "the points are collinear"
        raise GeometryError(msg)
    normals = normals[good] / norm[good, None]
    offsets = -np.sum(normals * p0[good], axis=1)
    subset = points[rng.choice(len(points), size=min(len(points), max_score_points), replace=False)]
    tolerance = _tolerance(subset[:, 2], noise, sigmas)
    scores = (np.abs(subset @ normals.T + offsets) <= tolerance[:, None]).sum(axis=0)
    normal, offset = normals[np.argmax(scores)], offsets[np.argmax(scores)]
    inliers = np.abs(points @ normal + offset) <= _tolerance(points[:, 2], noise, sigmas)
    return fit_plane(points[inliers]) if inliers.sum() >= 3 else (normal, float(offset))


def fit_plane(points: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], float]:
    """Least-squares (unit normal facing the origin side, offset) of (N, 3) points."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    normal = vt[2]
    offset = -float(normal @ centroid)
    if offset < 0:
        normal, offset = -normal, -offset
    return normal, offset


def _refine(
    points: npt.NDArray[np.float32],
    normal: npt.NDArray[np.float64],
    offset: float,
    noise: float,
    sigmas: float,
    rng: np.random.Generator,
    *,
    iterations: int = 3,
    max_fit_points: int = 100_000,
) -> tuple[npt.NDArray[np.float64], float, npt.NDArray[np.bool_], float]:
    """Refit on full-resolution inliers, re-estimating sigma/z**2 robustly (MAD) each time."""
    valid = np.isfinite(points).all(axis=2)
    flat = points[valid].astype(np.float64)
    z = flat[:, 2]
    for _ in range(iterations):
        residual = np.abs(flat @ normal + offset)
        inliers = residual <= _tolerance(z, noise, sigmas)
        if inliers.sum() < 3:
            break
        chosen = np.flatnonzero(inliers)
        if chosen.size > max_fit_points:
            chosen = chosen[rng.integers(0, chosen.size, size=max_fit_points)]
        normal, offset = fit_plane(flat[chosen])
        residual = np.abs(flat[chosen] @ normal + offset)
        noise = max(robust_sigma(residual / z[chosen] ** 2), 1e-4)
    mask = np.zeros(valid.shape, dtype=bool)
    mask[valid] = np.abs(flat @ normal + offset) <= _tolerance(z, noise, sigmas)
    return normal, offset, mask, noise


def _check_size(inliers: npt.NDArray[np.bool_], min_fraction: float) -> None:
    share = inliers.sum() / inliers.size
    if share < min_fraction:
        msg = (
            f"no main plane: the largest plane covers {100 * share:.1f}% of the image "
            f"(at least {100 * min_fraction:.0f}% needed)"
        )
        raise GeometryError(msg)


def _tolerance(
    z: npt.NDArray[np.floating], noise: float, sigmas: float
) -> npt.NDArray[np.floating]:
    """Inlier distance in metres at depth ``z``: ``sigmas`` noise sigmas, at least 1 mm."""
    return np.maximum(sigmas * noise * z * z, 1e-3)


def _inside_extent(
    points: npt.NDArray[np.float32], inlier_points: npt.NDArray[np.float32], plane: Plane
) -> npt.NDArray[np.bool_]:
    """(N,) mask of (N, 3) points whose foot on the plane lies inside the inliers' hull."""
    frame = plane.frame.inverse()
    inlier_uv = frame.apply(inlier_points)[:, :2].astype(np.float32)
    hull = cv2.convexHull(inlier_uv)[:, 0, :].astype(np.float64)
    uv = frame.apply(points)[:, :2]
    edges = np.roll(hull, -1, axis=0) - hull
    cross = edges[:, 0] * (uv[:, None, 1] - hull[:, 1]) - edges[:, 1] * (
        uv[:, None, 0] - hull[:, 0]
    )
    area = np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    return np.all(cross * np.sign(area) >= 0, axis=1)


def _coherent(
    inliers: npt.NDArray[np.bool_],
    normals: npt.NDArray[np.float32],
    normal: npt.NDArray[np.float64],
    *,
    max_tilt: float = 20.0,
) -> npt.NDArray[np.bool_]:
    """Drop connected pieces of ``inliers`` whose normals mostly disagree with the plane's.

    A surface crossing the plane (a wall meeting the table's extension) leaves a band of
    points within the distance tolerance; its normals give it away.
    """
    count, components = cv2.connectedComponents(inliers.astype(np.uint8), connectivity=8)
    pieces = cast("npt.NDArray[np.int32]", components)
    with np.errstate(invalid="ignore"):
        agree = normals @ normal.astype(np.float32) >= math.cos(math.radians(max_tilt))
    known = np.isfinite(normals).all(axis=2)
    votes_for = np.bincount(pieces[inliers & known & agree], minlength=count)
    votes_all = np.bincount(pieces[inliers & known], minlength=count)
    keep = votes_for * 2 >= votes_all
    keep[0] = False
    return keep[pieces] & inliers


def _fill_holes(
    labels: npt.NDArray[np.uint8], valid: npt.NDArray[np.bool_], max_fill: int
) -> npt.NDArray[np.uint8]:
    """Give holes in the depth the label of the nearest valid pixel within ``max_fill``.

    A hole is a region without depth that the image border does not cut, or a small one:
    a large region at the border is where no surface is (beyond the table), not a hole.
    """
    if valid.all() or max_fill <= 0:
        return labels
    _, regions, stats, _ = cv2.connectedComponentsWithStats(
        (~valid).astype(np.uint8), connectivity=4
    )
    h, w = valid.shape
    x, y, bw, bh, area = stats.T
    at_border = (x == 0) | (y == 0) | (x + bw == w) | (y + bh == h)
    hole = ~at_border | (area <= 0.001 * h * w)
    hole[0] = False
    distance, (iy, ix) = ndimage.distance_transform_edt(~valid, return_indices=True)
    fill = hole[regions] & (distance <= max_fill)
    return np.where(fill, labels[iy, ix], labels).astype(np.uint8)
