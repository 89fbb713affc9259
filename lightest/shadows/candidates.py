"""Candidate point lights above the main plane (Jiddi et al., section 3.2).

The illumination is approximated by point lights spread over the space above the plane; the
solver picks those whose shadow maps match the illumination-ratio map. Candidates lie on
hemispherical shells around the plane centre, each shell sampled by a Fibonacci spiral (even
area per point), with more points on the shells at the distances where lights are expected.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

#: Shell radii in metres around the plane centre, and the share of candidates on each:
#: lights of interest are 1.2-3 m away, nearer and farther shells are sampled more sparsely.
DEFAULT_RADII = (0.6, 1.2, 1.6, 2.0, 2.5, 3.0, 3.5)
DEFAULT_WEIGHTS = (0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5)

_GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def plane_axes(normal: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(3, 3) rows e1, e2, n: an orthonormal right-handed frame with n the unit ``normal``.

    e1 is the camera x axis projected on the plane (the camera y axis if the plane is seen
    edge-on along x), so the frame depends on the plane only.
    """
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    n = n / np.linalg.norm(n)
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.array([0.0, 1.0, 0.0]) - n[1] * n
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(n, e1), n])


def candidate_lights(
    normal: npt.ArrayLike,
    offset: float,
    centroid: npt.ArrayLike,
    *,
    count: int = 512,
    radii: Sequence[float] = DEFAULT_RADII,
    weights: Sequence[float] | None = DEFAULT_WEIGHTS,
    min_elevation_deg: float = 15.0,
    rng: np.random.Generator | int | None = None,
) -> npt.NDArray[np.float32]:
    """(count, 3) float32 candidate light positions in the camera frame (metres).

    The plane is ``normal . x + offset = 0`` with ``normal`` pointing to the camera side,
    where the lights are; shells are centred on ``centroid`` projected onto the plane.
    ``radii``: shell radii in metres; ``weights``: relative share of candidates per shell
    (None: even). Directions keep ``min_elevation_deg`` above the plane, lower lights casting
    shadows longer than any table. ``rng``: None gives a fixed spiral phase per shell, a seed
    or generator a random one (a different but equally even sampling).
    """
    shell_radii = np.asarray(radii, dtype=np.float64)
    shares = np.ones_like(shell_radii) if weights is None else np.asarray(weights, dtype=np.float64)
    if shell_radii.ndim != 1 or shell_radii.size == 0 or np.any(shell_radii <= 0):
        msg = f"radii must be positive metres, got {shell_radii.tolist()}"
        raise ValueError(msg)
    if shares.shape != shell_radii.shape or np.any(shares < 0) or shares.sum() <= 0:
        msg = f"weights must be {shell_radii.size} non-negative numbers, got {shares.tolist()}"
        raise ValueError(msg)
    if count < 1:
        msg = f"count must be at least 1, got {count}"
        raise ValueError(msg)
    if not 0.0 <= min_elevation_deg < 90.0:
        msg = f"min_elevation_deg must be in [0, 90), got {min_elevation_deg}"
        raise ValueError(msg)
    axes = plane_axes(normal)
    n = np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal)
    centre = np.asarray(centroid, dtype=np.float64).reshape(3)
    centre = centre - (n @ centre + offset / np.linalg.norm(normal)) * n
    per_shell = _apportion(count, shares)
    if rng is None:
        phases = np.arange(shell_radii.size) * _GOLDEN_ANGLE / shell_radii.size
    else:
        phases = np.random.default_rng(rng).uniform(0.0, 2.0 * math.pi, shell_radii.size)
    lowest = math.sin(math.radians(min_elevation_deg))
    shells = [
        centre + radius * _spiral(k, lowest, phase) @ axes
        for radius, k, phase in zip(shell_radii, per_shell, phases, strict=True)
        if k > 0
    ]
    return np.concatenate(shells).astype(np.float32)


def _apportion(count: int, shares: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Split ``count`` into integers proportional to ``shares`` (largest remainders)."""
    exact = count * shares / shares.sum()
    out = np.floor(exact).astype(np.int64)
    out[np.argsort(out - exact)[: count - out.sum()]] += 1
    return out


def _spiral(k: int, lowest: float, phase: float) -> npt.NDArray[np.float64]:
    """(k, 3) unit directions, even in area over the cap of elevation sines in [lowest, 1]."""
    i = np.arange(k) + 0.5
    up = 1.0 - i / k * (1.0 - lowest)
    azimuth = phase + _GOLDEN_ANGLE * i
    ring = np.sqrt(1.0 - up * up)
    return np.stack([ring * np.cos(azimuth), ring * np.sin(azimuth), up], axis=1)
