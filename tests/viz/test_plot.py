"""Line plots of values over frames, as RGB images of the size asked."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.viz import plot_series

BLUE, RED, GREEN = (0, 0, 255), (255, 0, 0), (0, 160, 0)


def _pixels(image: np.ndarray, rgb: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the pixels exactly in ``rgb``."""
    return np.nonzero(np.all(image == rgb, axis=-1))


@pytest.mark.parametrize("size", [(900, 420), (320, 200)])
def test_the_image_has_the_size_asked(size: tuple[int, int]) -> None:
    image = plot_series([0, 1, 2], {"a": ([0.1, 0.5, 0.9], BLUE)}, title="t", size=size)
    assert image.shape == (size[1], size[0], 3) and image.dtype == np.uint8
    assert (image[0, -1] == 255).all(), "a white background"


def _line_rows(image: np.ndarray, rgb: tuple[int, int, int]) -> np.ndarray:
    """Rows of a series' pixels left of the legend (top right, its last 180 px)."""
    rows, cols = _pixels(image, rgb)
    return rows[cols < image.shape[1] - 180]


def test_higher_values_are_drawn_higher_and_flat_series_level() -> None:
    frames = list(range(0, 50, 5))
    series = {"low": ([0.25] * 10, BLUE), "high": ([0.75] * 10, RED)}
    image = plot_series(frames, series, title="levels")
    low, high = _line_rows(image, BLUE), _line_rows(image, RED)
    # A 2 px line with dots of radius 2 on it: a band 5 px high.
    assert len(low) > 500 and np.ptp(low) <= 4 and np.ptp(high) <= 4, "level lines"
    assert high.max() < low.min(), "0.75 above 0.25"


def test_values_outside_the_range_are_clamped_to_its_edges() -> None:
    frames = [0, 1, 2]
    inside = plot_series(frames, {"a": ([1.0] * 3, BLUE), "b": ([0.0] * 3, RED)}, title="t")
    outside = plot_series(frames, {"a": ([5.0] * 3, BLUE), "b": ([-2.0] * 3, RED)}, title="t")
    np.testing.assert_array_equal(inside, outside)


def test_absent_values_are_skipped_and_an_absent_series_has_only_its_legend() -> None:
    nan = float("nan")
    series = {"none": ([nan, nan, nan], GREEN), "some": ([0.5, nan, 0.5], BLUE)}
    image = plot_series([0, 1, 2], series, title="gaps")
    assert len(_line_rows(image, GREEN)) == 0
    rows, cols = _pixels(image, GREEN)
    assert len(rows) > 0 and np.ptp(rows) <= 4 and np.ptp(cols) <= 24, "the legend swatch"
    # The two present values are joined across the absent one.
    assert np.ptp(_line_rows(image, BLUE)) <= 4
