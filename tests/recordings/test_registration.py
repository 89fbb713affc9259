"""Depth-to-color registration against analytic geometry."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.camera import pixel_rays, project
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import DepthRegistration
from lightest.recordings.registration import scatter_min

COLOR = Intrinsics(width=160, height=120, fx=150.0, fy=150.0, cx=79.5, cy=59.5)
DEPTH = Intrinsics(width=120, height=90, fx=105.0, fy=105.0, cx=59.5, cy=44.5)


def _rotation_y(degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _plane_depth(intrinsics: Intrinsics, normal: np.ndarray, offset: float) -> np.ndarray:
    """Depth z of the plane n·x + d = 0 along every pixel ray of a camera."""
    rays = pixel_rays(intrinsics).astype(np.float64)
    return -offset / (rays @ normal)


def test_identity_is_a_pure_scale() -> None:
    reg = DepthRegistration(COLOR, COLOR, Extrinsics(), depth_units=0.001)
    raw = np.arange(COLOR.width * COLOR.height, dtype=np.uint16).reshape(COLOR.height, -1)
    out = reg(raw)
    assert out.dtype == np.float32
    assert np.isnan(out[0, 0])
    np.testing.assert_array_equal(
        out.ravel()[1:], raw.ravel()[1:].astype(np.float32) * np.float32(0.001)
    )


def test_tilted_plane_lands_where_geometry_says() -> None:
    # A plane seen by both cameras; the depth camera sits 5 cm left, rotated 2 degrees.
    normal_c = np.array([0.0, -0.6, -0.8])
    offset_c = 1.2  # n·x + d = 0 in the color frame: about 1.5 m ahead
    depth_to_color = Extrinsics(_rotation_y(2.0), np.array([0.05, 0.0, 0.002]))
    color_to_depth = depth_to_color.inverse()
    # The same plane in the depth frame.
    normal_d = color_to_depth.rotation @ normal_c
    offset_d = offset_c - normal_c @ depth_to_color.translation
    z_depth = _plane_depth(DEPTH, normal_d, offset_d)
    raw = np.round(z_depth / 0.0001).astype(np.uint16)
    reg = DepthRegistration(DEPTH, COLOR, depth_to_color, depth_units=0.0001)
    out = reg(raw)
    expected = _plane_depth(COLOR, normal_c, offset_c)
    covered = np.isfinite(out)
    # The depth camera sees almost all of the color view: the footprint splat leaves no holes
    # inside, only a sliver at the border the depth camera does not reach.
    assert covered[10:-10, 10:-10].all()
    assert covered.mean() > 0.9
    covered[:2], covered[-2:], covered[:, :2], covered[:, -2:] = False, False, False, False
    error = np.abs(out - expected)[covered]
    # Splats land on the nearest pixel (half a pixel off) and gaps take the nearest depth
    # within one pixel: the error is bounded by the depth change across 1.5 color pixels.
    dz_dv, dz_du = np.gradient(expected)
    one_pixel = (np.abs(dz_du) + np.abs(dz_dv))[covered]
    assert np.mean(error <= one_pixel * 1.5 + 2e-4) > 0.999
    assert np.percentile(error / one_pixel, 99) < 1.2
    assert np.median(error / one_pixel) < 0.5


def test_nearest_surface_wins() -> None:
    far, near = 2.0, 1.0
    raw = np.full((DEPTH.height, DEPTH.width), far, dtype=np.float32)
    raw[30:60, 40:80] = near
    extr = Extrinsics(np.eye(3), np.array([0.06, 0.0, 0.0]))
    out = DepthRegistration(DEPTH, COLOR, extr, depth_units=1.0)(raw)
    # The near block's footprint in the color image; at its centre only near depth remains.
    rays = pixel_rays(DEPTH)[45, 60] * near
    u, v = project(extr.apply(rays[None]), COLOR)
    assert out[round(v[0]), round(u[0])] == pytest.approx(near)
    # The parallax shift: far background is visible beside the block, near never behind it.
    assert np.nanmax(out) == pytest.approx(far)
    assert np.nanmin(out) == pytest.approx(near)


def test_scatter_min_matches_unbuffered_minimum() -> None:
    rng = np.random.default_rng(3)
    idx = rng.integers(0, 500, size=5000)
    values = rng.random(5000).astype(np.float32)
    out = np.full(500, np.inf, dtype=np.float32)
    scatter_min(out, idx, values)
    expected = np.full(500, np.inf, dtype=np.float32)
    np.minimum.at(expected, idx, values)
    np.testing.assert_array_equal(out, expected)


def test_wrong_depth_shape_is_refused() -> None:
    reg = DepthRegistration(DEPTH, COLOR, Extrinsics(), depth_units=0.001)
    with pytest.raises(ValueError, match="does not match"):
        reg(np.zeros((10, 10), dtype=np.uint16))
