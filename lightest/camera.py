"""The camera model: pixel rays and projection through the librealsense lens models.

Numpy only, so that the recordings (registration) and every package above them can share it
without pulling in the scene-geometry stack.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.interfaces import Intrinsics


#: Fixed-point iterations inverting the lens model (converges to < 1e-6 px for the
#: distortion of depth and color cameras).
UNDISTORT_ITERATIONS = 20


def pixel_rays(intrinsics: Intrinsics, *, offset: float = 0.0) -> npt.NDArray[np.float32]:
    """Unit-depth rays (H, W, 3) through every pixel centre (shifted by ``offset`` pixels
    along both axes, e.g. -0.5 for the top-left corners), lens distortion removed as
    librealsense's ``rs2_deproject_pixel_to_point`` does."""
    v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width].astype(np.float64) + offset
    x = (u - intrinsics.cx) / intrinsics.fx
    y = (v - intrinsics.cy) / intrinsics.fy
    if intrinsics.distorted:
        x, y = _undistort(x, y, intrinsics)
    return np.stack([x, y, np.ones_like(x)], axis=-1).astype(np.float32)


def project(
    points: npt.NDArray[np.floating], intrinsics: Intrinsics
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Pixel coordinates (u, v) of (N, 3) points in front of the camera, as librealsense's
    ``rs2_project_point_to_pixel``."""
    x = points[:, 0] / points[:, 2]
    y = points[:, 1] / points[:, 2]
    if intrinsics.distorted:
        x, y = distort(x, y, intrinsics)
    return intrinsics.fx * x + intrinsics.cx, intrinsics.fy * y + intrinsics.cy


def _undistort(
    xd: npt.NDArray[np.float64], yd: npt.NDArray[np.float64], intrinsics: Intrinsics
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    if intrinsics.model == "inverse_brown_conrady":
        # The coefficients of this model describe the undistortion itself (closed form).
        return _brown_conrady(xd, yd, intrinsics.coeffs)
    x, y = xd.copy(), yd.copy()
    for _ in range(UNDISTORT_ITERATIONS):
        px, py = distort(x, y, intrinsics)
        x -= px - xd
        y -= py - yd
    return x, y


def distort(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], intrinsics: Intrinsics
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Distorted normalized coordinates of undistorted ones (x, y at unit depth), as
    librealsense's ``rs2_project_point_to_pixel``."""
    k1, k2, p1, p2, k3 = intrinsics.coeffs
    if intrinsics.model == "kannala_brandt4":
        r = np.hypot(x, y)
        theta = np.arctan(r)
        t2 = theta * theta
        theta_d = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (p1 + t2 * p2))))
        scale = np.where(r > 1e-12, theta_d / np.maximum(r, 1e-12), 1.0)
        return x * scale, y * scale
    if intrinsics.model == "brown_conrady":
        return _brown_conrady(x, y, intrinsics.coeffs)
    # modified and inverse Brown-Conrady: librealsense applies the tangential terms to the
    # radially distorted point, with the undistorted radius.
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    x, y = x * radial, y * radial
    return (
        x + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
        y + 2 * p2 * x * y + p1 * (r2 + 2 * y * y),
    )


def _brown_conrady(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], coeffs: tuple[float, ...]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """OpenCV's plumb-bob polynomial (k1, k2, p1, p2, k3)."""
    k1, k2, p1, p2, k3 = coeffs
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (
        x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
        y * radial + 2 * p2 * x * y + p1 * (r2 + 2 * y * y),
    )
