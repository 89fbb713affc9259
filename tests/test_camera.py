"""The camera model: pixel rays and projection through the librealsense lens models."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.camera import pixel_rays, project
from lightest.interfaces import Intrinsics


@pytest.mark.parametrize(
    ("model", "coeffs"),
    [
        ("brown_conrady", (0.1, -0.05, 0.001, -0.002, 0.01)),
        ("modified_brown_conrady", (-0.05, 0.02, 0.0005, 0.0003, 0.0)),
        ("kannala_brandt4", (0.05, -0.01, 0.002, -0.001, 0.0)),
    ],
)
def test_distortion_round_trip(model: str, coeffs: tuple[float, ...]) -> None:
    camera = Intrinsics(64, 48, 60.0, 61.0, 31.7, 23.2, model=model, coeffs=coeffs)  # type: ignore[arg-type]
    rays = pixel_rays(camera).reshape(-1, 3).astype(np.float64)
    u, v = project(rays, camera)
    grid_v, grid_u = np.mgrid[0:48, 0:64]
    np.testing.assert_allclose(u, grid_u.ravel(), atol=1e-3)
    np.testing.assert_allclose(v, grid_v.ravel(), atol=1e-3)


def test_known_values_of_librealsense_lens_models() -> None:
    # Worked by hand from rs2_project_point_to_pixel / rs2_deproject_pixel_to_point:
    # x = y = 0.2, r2 = 0.08, k1 = 0.1 -> radial 1.008, x' = 0.2016, then tangential with
    # p1 = 0.01 and the undistorted r2: x'' = 0.2016 + 2 * 0.01 * 0.2016**2 = 0.20241...
    coeffs = (0.1, 0.0, 0.01, 0.0, 0.0)
    modified = Intrinsics(10, 10, 100.0, 100.0, 0.0, 0.0, "modified_brown_conrady", coeffs)
    u, v = project(np.array([[0.2, 0.2, 1.0]]), modified)
    assert u[0] == pytest.approx(100 * (0.2016 + 2 * 0.01 * 0.2016**2))
    assert v[0] == pytest.approx(100 * (0.2016 + 0.01 * (0.08 + 2 * 0.2016**2)))
    # inverse_brown_conrady deprojects in closed form: the polynomial maps distorted to ideal.
    inverse = Intrinsics(3, 3, 10.0, 10.0, 0.0, 0.0, "inverse_brown_conrady", coeffs)
    ray = pixel_rays(inverse)[2, 2]  # pixel (2, 2): x = y = 0.2, r2 = 0.08
    assert ray[0] == pytest.approx(0.2 * 1.008 + 2 * 0.01 * 0.2 * 0.2)
    assert ray[1] == pytest.approx(0.2 * 1.008 + 0.01 * (0.08 + 2 * 0.2 * 0.2))
