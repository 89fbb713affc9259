"""Ground truth for the solver: the plane z = 0, box and sphere occluders, point lights.

Visibility is an exact segment test from each plane sample to each light; ratio maps follow
the model ``delta = L_a + sum_i L_i O_i`` with ``L_a + sum L_i = 1``, then noise, outliers and
unknown pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np
import pytest

from lightest.shadows import SampleGrid, edge_band
from lightest.solve import ShadowBank

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Half extents (m) of the sampled plane rectangle, centred on the origin.
HALF_X, HALF_Y = 0.6, 0.45


@dataclass(frozen=True)
class Box:
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@dataclass(frozen=True)
class Sphere:
    centre: tuple[float, float, float]
    radius: float


#: Occluders standing on the plane.
OCCLUDERS = (
    Box((-0.25, 0.0, 0.0), (-0.05, 0.15, 0.25)),
    Box((0.15, -0.2, 0.0), (0.25, -0.1, 0.35)),
    Sphere((0.15, 0.2, 0.08), 0.08),
)


def _blocked(occluder: Box | Sphere, points: Array, lights: Array) -> npt.NDArray[np.bool_]:
    """(K, N) whether the segment from each (N, 3) point to each (K, 3) light meets it."""
    # Per-coordinate (K, N) arrays: reductions over a length-3 axis are slow in numpy.
    p = [points[:, c].astype(np.float32)[None] for c in range(3)]
    d = [lights[:, c].astype(np.float32)[:, None] - p[c] for c in range(3)]
    if isinstance(occluder, Box):
        t_in, t_out = np.zeros_like(d[0]), np.ones_like(d[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            for c in range(3):
                t1 = (occluder.lo[c] - p[c]) / d[c]
                t2 = (occluder.hi[c] - p[c]) / d[c]
                t_in = np.fmax(t_in, np.fmin(t1, t2))
                t_out = np.fmin(t_out, np.fmax(t1, t2))
        return t_out >= t_in
    to_centre = [occluder.centre[c] - p[c] for c in range(3)]
    along = sum(d[c] * to_centre[c] for c in range(3)) / sum(d[c] * d[c] for c in range(3))
    along = np.clip(along, 0.0, 1.0)
    gap = sum((along * d[c] - to_centre[c]) ** 2 for c in range(3))
    return gap < occluder.radius**2


def visibility(points: Array, lights: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    """(K, N) 1 where a (K, 3) light sees an (N, 3) plane point, in chunks of lights."""
    lights = np.asarray(lights, dtype=np.float64).reshape(-1, 3)
    out = np.ones((len(lights), len(points)), dtype=np.uint8)
    for start in range(0, len(lights), 16):
        chunk = lights[start : start + 16]
        hit = np.zeros((len(chunk), len(points)), dtype=bool)
        for occluder in OCCLUDERS:
            hit |= _blocked(occluder, points, chunk)
        out[start : start + 16] = ~hit
    return out


def _plane_grid(n_x: int, n_y: int) -> tuple[Array, npt.NDArray[np.bool_]]:
    """(n_y * n_x, 3) grid points of the plane, row-major, and (n_y, n_x) which lie outside
    the occluders' footprints."""
    x, y = np.meshgrid(np.linspace(-HALF_X, HALF_X, n_x), np.linspace(-HALF_Y, HALF_Y, n_y))
    points = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    outside = np.ones(len(points), dtype=bool)
    for occ in OCCLUDERS:
        if isinstance(occ, Box):
            inside = np.all((points[:, :2] >= occ.lo[:2]) & (points[:, :2] <= occ.hi[:2]), axis=1)
        else:
            inside = np.linalg.norm(points[:, :2] - occ.centre[:2], axis=1) < occ.radius
        outside &= ~inside
    return points, outside.reshape(n_y, n_x)


def plane_points(n_x: int = 164, n_y: int = 123) -> Array:
    """(N, 3) grid samples of the plane outside the occluders' footprints (N ~ 20k)."""
    points, outside = _plane_grid(n_x, n_y)
    return points[outside.ravel()]


def candidates(shells: int, directions: int) -> Array:
    """(shells * directions, 3) candidates on hemispherical shells 0.8-3.6 m from the centre,
    Fibonacci-spread directions 20-88 degrees above the plane."""
    i = np.arange(directions) + 0.5
    lo, hi = np.sin(np.radians(20.0)), np.sin(np.radians(88.0))
    z = lo + (hi - lo) * i / directions
    azimuth = np.pi * (1.0 + 5**0.5) * i
    ring = np.sqrt(1.0 - z * z)
    unit = np.column_stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z])
    radii = np.linspace(0.8, 3.6, shells)
    return (radii[:, None, None] * unit[None]).reshape(-1, 3)


def light_at(distance: float, elevation_deg: float, azimuth_deg: float) -> Array:
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    return distance * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def falloff(points: Array) -> Callable[[Array, npt.NDArray[np.intp] | None], Array]:
    """Cosine / r² irradiance of unit lights over that at the origin (the plane is z = 0,
    so the cosine is the height over r and the factor ``(r_origin / r)³``)."""

    def unshadowed(positions: Array, pixels: npt.NDArray[np.intp] | None = None) -> Array:
        samples = points if pixels is None else points[pixels]
        r2 = np.sum((positions[:, None] - samples[None]) ** 2, axis=2)
        return (np.sum(positions**2, axis=1)[:, None] / r2) ** 1.5

    return unshadowed


def ratio_map(
    maps: npt.ArrayLike,
    intensities: npt.ArrayLike,
    rng: np.random.Generator,
    *,
    noise: float = 0.02,
    outliers: float = 0.02,
    unknown: float = 0.05,
) -> npt.NDArray[np.float32]:
    """(N,) ratio map of (k, N) visibility with intensities (k,), the ambient the rest."""
    maps = np.asarray(maps, dtype=np.float64).reshape(-1, np.shape(maps)[-1])
    intensities = np.asarray(intensities, dtype=np.float64).reshape(-1)
    delta = 1.0 - intensities.sum() + intensities @ maps
    delta = delta + rng.normal(0.0, noise, delta.shape)
    bad = rng.random(delta.shape) < outliers
    delta[bad] = rng.uniform(0.0, 1.5, int(bad.sum()))
    delta[rng.random(delta.shape) < unknown] = np.nan
    return delta.astype(np.float32)


def ratio_map_rgb(
    maps: npt.ArrayLike,
    intensities: npt.ArrayLike,
    colors: npt.ArrayLike,
    ambient_color: npt.ArrayLike,
    rng: np.random.Generator,
    *,
    noise: float = 0.02,
) -> tuple[npt.NDArray[np.float32], Array]:
    """(N, 3) per-channel ratio map and the (3,) lit irradiance it is relative to.

    Light i adds ``L_i * color_i`` (colors with largest channel 1), the ambient
    ``L_a * ambient_color``; each channel is divided by its fully lit irradiance.
    """
    maps = np.asarray(maps, dtype=np.float64)
    intensities = np.asarray(intensities, dtype=np.float64)
    sources = (
        np.vstack([ambient_color, colors]) * np.append(1 - intensities.sum(), intensities)[:, None]
    )
    lit = sources.sum(axis=0)
    irradiance = sources[0] + maps.T @ sources[1:]
    delta = irradiance / lit + rng.normal(0.0, noise, irradiance.shape)
    return delta.astype(np.float32), lit


@dataclass(frozen=True)
class Scene:
    """Plane samples, a candidate bank over them, and a render callable for refinement.

    ``layout``: (h, w) the samples' places on their grid (row-major), for edge bands."""

    points: Array
    bank: ShadowBank
    layout: npt.NDArray[np.bool_]

    def render(self, lights: Array) -> npt.NDArray[np.uint8]:
        return visibility(self.points, lights)

    def maps(self, lights: npt.ArrayLike) -> npt.NDArray[np.uint8]:
        return visibility(self.points, lights)

    def edge_band(self, shadow: npt.NDArray[np.bool_], width: int) -> npt.NDArray[np.bool_]:
        return edge_band(self.layout, shadow, width)

    @property
    def grid(self) -> SampleGrid:
        return SampleGrid(self.layout)


def make_scene(shells: int, directions: int) -> Scene:
    points, layout = _plane_grid(164, 123)
    points = points[layout.ravel()]
    positions = candidates(shells, directions)
    bank = ShadowBank.from_visibility(positions, visibility(points, positions))
    return Scene(points, bank, layout)


@pytest.fixture(scope="session")
def scene() -> Scene:
    """M = 512 candidates (8 shells x 64 directions), N ~ 19k pixels."""
    return make_scene(8, 64)


@pytest.fixture(scope="session")
def truth() -> SimpleNamespace:
    """The ground-truth helpers above, for tests to build their own lights and ratio maps."""
    return SimpleNamespace(
        light_at=light_at,
        ratio_map=ratio_map,
        falloff=falloff,
        ratio_map_rgb=ratio_map_rgb,
        visibility=visibility,
        plane_points=plane_points,
    )
