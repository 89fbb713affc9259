from __future__ import annotations

import math

import numpy as np
import pytest

from lightest.shadows import candidate_lights
from lightest.shadows.candidates import plane_axes

# An oblique table 1.2 m in front of the camera, normal toward the camera.
NORMAL = np.array([0.0, -0.8, -0.6])
CENTROID = np.array([0.1, 0.2, 1.5])
OFFSET = float(-NORMAL @ CENTROID)


def _polar(lights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from the centroid and elevation sine above the plane of every light."""
    rel = lights.astype(np.float64) - CENTROID
    distance = np.linalg.norm(rel, axis=1)
    return distance, rel @ NORMAL / distance


def test_default_set_is_at_least_512_above_the_plane() -> None:
    lights = candidate_lights(NORMAL, OFFSET, CENTROID)
    assert lights.shape == (512, 3)
    assert lights.dtype == np.float32
    distance, elevation = _polar(lights)
    assert elevation.min() >= math.sin(math.radians(15.0)) - 1e-5
    assert distance.min() > 0.59 and distance.max() < 3.51
    # Most candidates sit where lights are expected, 1.2-3 m from the plane centre.
    assert np.mean((distance > 1.19) & (distance < 3.01)) >= 0.75


def test_shells_cover_the_hemisphere_evenly() -> None:
    lights = candidate_lights(NORMAL, OFFSET, CENTROID, count=600, radii=(2.0,), weights=None)
    _, elevation = _polar(lights)
    directions = (lights - CENTROID) / 2.0
    # Random directions above 15 degrees elevation all have a candidate close by: the
    # spiral leaves no hole (a 600-point cap has a spacing of about 5 degrees).
    rng = np.random.default_rng(1)
    probe = rng.normal(size=(4000, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    probe = probe[probe @ NORMAL > math.sin(math.radians(16.0))]
    nearest = np.degrees(np.arccos(np.clip((probe @ directions.T).max(axis=1), -1, 1)))
    assert nearest.max() < 6.0
    # Even in area: as many candidates above and below the median elevation sine of the cap.
    lowest = math.sin(math.radians(15.0))
    assert abs(np.mean(elevation > (1 + lowest) / 2) - 0.5) < 0.01


def test_count_split_follows_the_weights() -> None:
    lights = candidate_lights(
        NORMAL, OFFSET, CENTROID, count=1000, radii=(1.0, 2.0, 3.0), weights=(1, 2, 1)
    )
    distance, _ = _polar(lights)
    assert np.bincount(np.rint(distance).astype(int))[1:].tolist() == [250, 500, 250]


def test_deterministic_unless_given_an_rng() -> None:
    first = candidate_lights(NORMAL, OFFSET, CENTROID, count=256)
    assert np.array_equal(first, candidate_lights(NORMAL, OFFSET, CENTROID, count=256))
    other = candidate_lights(NORMAL, OFFSET, CENTROID, count=256, rng=7)
    assert not np.allclose(first, other)
    assert np.array_equal(other, candidate_lights(NORMAL, OFFSET, CENTROID, count=256, rng=7))
    distance, elevation = _polar(other)
    assert np.allclose(np.sort(distance), np.sort(_polar(first)[0]), atol=1e-5)
    assert elevation.min() >= math.sin(math.radians(15.0)) - 1e-5


def test_unnormalized_plane_and_off_plane_centroid() -> None:
    lifted = CENTROID + 0.3 * NORMAL  # shells are centred on its foot on the plane
    scaled = candidate_lights(3 * NORMAL, 3 * OFFSET, lifted, count=128)
    assert np.allclose(scaled, candidate_lights(NORMAL, OFFSET, CENTROID, count=128), atol=1e-5)


def test_plane_axes_are_orthonormal_and_right_handed() -> None:
    axes = plane_axes(NORMAL * 2)
    assert np.allclose(axes @ axes.T, np.eye(3))
    assert np.allclose(np.cross(axes[0], axes[1]), axes[2])
    assert np.allclose(axes[2], NORMAL)
    assert np.allclose(plane_axes([1.0, 0.0, 0.0])[2], [1.0, 0.0, 0.0])


@pytest.mark.parametrize(
    "options",
    [
        {"count": 0},
        {"radii": ()},
        {"radii": (1.0, -2.0)},
        {"weights": (1.0,)},
        {"min_elevation_deg": 90.0},
    ],
)
def test_bad_options_raise(options: dict) -> None:
    with pytest.raises(ValueError, match="must"):
        candidate_lights(NORMAL, OFFSET, CENTROID, **options)
