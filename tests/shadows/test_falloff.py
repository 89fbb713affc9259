"""The searched light space and the unshadowed falloff on the plane, against cos / r²."""

from __future__ import annotations

import numpy as np

from lightest.shadows import LightSpace, PlaneFalloff

#: The plane z = 0 seen from above: its normal (0, 0, 1), the centre at the origin.
SPACE = LightSpace(np.array([0.0, 0.0, 1.0]), 0.0, np.zeros(3), reach=3.0, min_height=0.05)


def test_falloff_is_the_cosine_over_r_squared_relative_to_the_centre() -> None:
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-1, 1, (500, 2)), np.zeros(500)])
    points[0] = 0.0  # the centre itself
    lights = np.array([[0.0, 0.0, 1.0], [0.4, -0.3, 0.8]])
    factor = PlaneFalloff(points, SPACE)(lights)
    for light, row in zip(lights, factor, strict=True):
        to_light = light - points
        r = np.linalg.norm(to_light, axis=1)
        irradiance = to_light[:, 2] / r**3  # cos(incidence) / r²
        centre = light[2] / np.linalg.norm(light) ** 3
        np.testing.assert_allclose(row, irradiance / centre, rtol=1e-12)
    assert factor[0, 0] == 1.0
    # On a subset of the samples, the same numbers.
    pixels = np.array([3, 1, 400])
    np.testing.assert_array_equal(PlaneFalloff(points, SPACE)(lights, pixels), factor[:, pixels])


def test_no_falloff_outside_the_space() -> None:
    points = np.zeros((4, 3))
    outside = np.array([[0.0, 0.0, 0.01], [0.0, 0.0, -1.0], [5.0, 0.0, 1.0]])
    np.testing.assert_array_equal(SPACE.contains(outside), [False, False, False])
    assert SPACE.contains([[0.0, 0.0, 1.0]]).all()
    np.testing.assert_array_equal(PlaneFalloff(points, SPACE)(outside), 0.0)
