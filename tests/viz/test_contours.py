"""Shadow-mask outlines drawn over a frame in each light's color."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from lightest.viz import draw_shadow_contours, light_color

GREY = 90


def _boundary(mask: np.ndarray) -> np.ndarray:
    """The mask's pixels with a 4-neighbour outside it."""
    return mask & ~ndimage.binary_erosion(mask)


def _frame() -> np.ndarray:
    return np.full((40, 60, 3), GREY, dtype=np.uint8)


def test_the_outline_lies_on_the_boundary_in_the_light_color() -> None:
    mask = np.zeros((40, 60), dtype=bool)
    mask[10:30, 15:45] = True
    frame = _frame()
    out = draw_shadow_contours(frame, [mask], [2])
    assert out.shape == frame.shape and out.dtype == np.uint8
    exact = np.all(out == light_color(2), axis=-1)
    boundary = _boundary(mask)
    assert exact[boundary].all(), "every boundary pixel in the light's color"
    # The 2 px line and its antialiased fringe stay within 2 px (chessboard) of the
    # boundary: the rest of the frame is untouched.
    changed = np.any(out != GREY, axis=-1)
    near = ndimage.binary_dilation(boundary, np.ones((3, 3), dtype=bool), iterations=2)
    assert changed[boundary].all() and not (changed & ~near).any()
    assert (frame == GREY).all(), "the input frame is left as it was"


def test_each_light_in_its_own_color_and_a_coarse_mask_scaled_to_the_frame() -> None:
    first = np.zeros((20, 30), dtype=bool)
    first[2:8, 3:10] = True
    second = np.zeros((40, 60), dtype=bool)
    second[20:36, 30:56] = True
    out = draw_shadow_contours(_frame(), [first, second], [0, 7])
    # The (20, 30) mask covers the frame at twice its resolution.
    full = np.kron(first, np.ones((2, 2), dtype=bool))
    assert np.all(out[_boundary(full)] == light_color(0), axis=-1).all()
    assert np.all(out[_boundary(second)] == light_color(7), axis=-1).all()
    assert light_color(0) != light_color(7)


def test_light_colors_are_stable_and_cycle() -> None:
    colors = [light_color(i) for i in range(6)]
    assert len(set(colors)) == 6
    assert colors[0] == (230, 25, 35), "red first, as in the paper's figures"
    assert [light_color(i + 6) for i in range(6)] == colors


def test_no_masks_no_change() -> None:
    frame = _frame()
    np.testing.assert_array_equal(draw_shadow_contours(frame, [], []), frame)
