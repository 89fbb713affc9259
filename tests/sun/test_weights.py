"""The boundary weights on point-sampled spheres with a known sun: a shadow cast across a
sphere's sunny side must not pass for the terminator (the low-sun failure of a validation
day), while a visible terminator keeps its weight."""

from __future__ import annotations

import math

import numpy as np

from lightest.sun.boundary import BoundaryFinder
from lightest.sun.direction import ransac_direction
from lightest.sun.labels import SHADOW, SUNLIT, ScenePoints

#: Sun-to-sky ratio k of the shading model (a sky share f = 0.25, a high sun).
K = 4.0
#: Where the labels begin on the sunny side (the votes' dim band, n.L ~ 0.3).
BAND = 0.3
#: Unit vector towards the camera: only the sphere caps facing it are sampled.
VIEW = np.array([0.0, 0.0, 1.0])


def _unit(v: list[float]) -> np.ndarray:
    return np.asarray(v, dtype=np.float64) / np.linalg.norm(v)


def _spheres(centres: list[list[float]], radius: float = 0.1, spacing: float = 0.01) -> tuple:
    """Scene points on the camera-facing caps (n.VIEW > 0.3) of spheres: Fibonacci samples
    about ``spacing`` apart; returns the points and each one's sphere."""
    count = int(4 * math.pi * radius**2 / spacing**2)
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    ring = np.sqrt(1.0 - z * z)
    normals = np.stack([ring * np.cos(phi), ring * np.sin(phi), z], axis=1)
    normals = normals[normals @ VIEW > 0.3]
    points = np.concatenate([np.asarray(c) + radius * normals for c in centres])
    owner = np.repeat(np.arange(len(centres)), len(normals))
    all_normals = np.tile(normals, (len(centres), 1))
    n = len(points)
    index = np.arange(n)
    scene = ScenePoints(1, (1, n), index, np.zeros((n, 2), int), points, all_normals)
    return scene, owner


def _frame(scene: ScenePoints, sun: np.ndarray, lit: np.ndarray) -> tuple:
    """Labels and shading (the albedo proxy is 1) of a frame: sky 1, plus K n.L in the sun
    (``lit``: not cast-shadowed); sunlit labels past the dim band, shadow ones where the
    sun does not reach."""
    facing = scene.normals @ sun
    sunny = lit & (facing > 0)
    shading = (1.0 + K * np.where(sunny, facing, 0.0)).astype(np.float32)
    labels = np.zeros(len(facing), dtype=np.int8)
    labels[sunny & (facing > BAND)] = SUNLIT
    labels[~sunny] = SHADOW
    return labels, shading


def _degrees(a: np.ndarray | None, b: np.ndarray) -> float:
    return 180.0 if a is None else math.degrees(math.acos(np.clip(a @ b, -1.0, 1.0)))


def test_a_shadow_cast_across_a_sunny_side_is_weighted_out() -> None:
    # The sun behind the camera: the terminators are beyond the visible caps, and a shadow
    # edge (a plane through the sun's direction, as any cast edge is) halves sphere 0.
    scene, owner = _spheres([[0.0, 0.0, 0.0], [0.45, 0.0, 0.0]])
    sun = _unit([0.2, 0.0, 1.0])
    cast = (owner == 0) & (scene.points[:, 1] > 0.0)
    labels, shading = _frame(scene, sun, ~cast)
    boundary = BoundaryFinder(scene).find(labels, shading)
    assert len(boundary.index) >= 10
    assert (boundary.normals @ sun > 0.05).all()  # sun-facing: no terminator among them
    # Their twins on sphere 1 are in the sun, and the step across is the full K n.L.
    assert np.median(boundary.weights) < 0.05  # measured 0
    # The paper's count, every boundary point alike: the cast edge's normals lie on the
    # great circle about -y, which it takes for the sun, 90 degrees off.
    paper = ransac_direction(boundary._replace(weights=np.ones(len(boundary.index))))
    assert _degrees(paper.direction, sun) > 60.0
    assert _degrees(paper.direction, np.array([0.0, -1.0, 0.0])) < 10.0
    # Weighted, the frame has too little support for any direction.
    weighted = ransac_direction(boundary)
    assert weighted.direction is None
    assert weighted.support < 1.0 < paper.support  # measured 0.4 and 53 bins


def test_a_visible_terminator_keeps_its_weight_and_gives_the_sun() -> None:
    # The sun from the side, 17 degrees towards the camera: both terminators are in view.
    scene, _ = _spheres([[0.0, 0.0, 0.0], [0.0, 0.45, 0.0]])
    sun = _unit([1.0, 0.0, 0.3])
    labels, shading = _frame(scene, sun, np.ones(len(scene), dtype=bool))
    boundary = BoundaryFinder(scene).find(labels, shading)
    assert (np.abs(boundary.normals @ sun) < math.sin(math.radians(15))).mean() > 0.9
    assert np.median(boundary.weights) > 0.4  # measured 0.53 (|B| and the step's ramp)
    estimate = ransac_direction(boundary)
    assert _degrees(estimate.direction, sun) < 5.0  # measured 2.8
    assert estimate.support >= 2.0  # measured 12
