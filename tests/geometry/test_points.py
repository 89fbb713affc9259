"""Organized point clouds and depth averaging."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.geometry import GeometryError, average_depth, block_mean, organized_points
from lightest.interfaces import Intrinsics


def test_organized_points_back_project_pixel_centres() -> None:
    intr = Intrinsics(4, 3, fx=2.0, fy=4.0, cx=1.5, cy=1.0)
    depth = np.full((3, 4), 2.0, np.float32)
    depth[0, 0] = 0.0
    points = organized_points(depth, intr)
    assert np.isnan(points[0, 0]).all()
    # Pixel (u=3, v=2): x = (3 - 1.5) / 2 * z, y = (2 - 1) / 4 * z.
    np.testing.assert_allclose(points[2, 3], [1.5, 0.5, 2.0])


def test_average_depth_median_ignores_holes_and_outliers() -> None:
    frames = [np.full((2, 2), v, np.float32) for v in (1.0, 1.1, 9.0)]
    frames[0][0, 0] = 0.0
    frames[1][0, 0] = np.nan
    frames[2][1, 1] = np.nan
    median = average_depth(frames)
    # (0, 0) has depth in one frame of three: a flying pixel's landing, not a surface.
    np.testing.assert_allclose(median, [[np.nan, 1.1], [1.1, 1.05]], rtol=1e-6)
    np.testing.assert_allclose(average_depth(frames, min_share=0.3)[0, 0], 9.0)
    mean = average_depth(frames, method="mean")
    assert mean[0, 1] == pytest.approx(11.1 / 3, rel=1e-6)
    assert np.isnan(average_depth([np.zeros((2, 2), np.float32)])).all()


def test_average_depth_rejects_empty_and_mixed_shapes() -> None:
    with pytest.raises(GeometryError):
        average_depth([])
    with pytest.raises(GeometryError, match="shape"):
        average_depth([np.ones((2, 2)), np.ones((2, 3))])


def test_block_mean_needs_half_the_block() -> None:
    values = np.arange(16, dtype=np.float32).reshape(4, 4, 1)
    values[0, 0] = values[0, 1] = values[1, 0] = np.nan
    out = block_mean(values, 2)
    assert np.isnan(out[0, 0, 0])
    assert out[1, 1, 0] == pytest.approx(np.mean([10, 11, 14, 15]))
