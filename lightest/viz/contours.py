"""Contours of the chosen lights' shadow maps drawn over the input frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

#: Per-light RGB colors, in the order of the paper's figures (red first, then green...).
LIGHT_COLORS = (
    (230, 25, 35),
    (40, 200, 60),
    (40, 90, 240),
    (250, 200, 20),
    (200, 40, 220),
    (20, 210, 220),
)


def light_color(light_id: int) -> tuple[int, int, int]:
    """A stable color per light id, so a tracked light keeps its color across frames."""
    return LIGHT_COLORS[light_id % len(LIGHT_COLORS)]


def draw_shadow_contours(
    color: npt.NDArray[np.uint8],
    shadows: Sequence[npt.NDArray[np.bool_]],
    ids: Sequence[int],
    *,
    thickness: int = 2,
) -> npt.NDArray[np.uint8]:
    """``color`` (H, W, 3) RGB with the outline of each (h, w) shadow mask (any resolution,
    scaled to the frame) in its light's color."""
    out = np.ascontiguousarray(color.copy())
    for mask, light_id in zip(shadows, ids, strict=True):
        contours = shadow_outlines(mask, out.shape[:2])
        cv2.drawContours(out, contours, -1, light_color(light_id), thickness, cv2.LINE_AA)
    return out


def shadow_outlines(
    mask: npt.NDArray[np.bool_], shape: tuple[int, int]
) -> list[npt.NDArray[np.int32]]:
    """Outer outlines of an (h, w) shadow mask scaled to a frame of ``shape`` (H, W): each
    (n, 1, 2) int32 x, y of the outline's pixels, as OpenCV draws them."""
    h, w = shape
    full = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
    contours, _ = cv2.findContours(full, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [np.asarray(contour, dtype=np.int32) for contour in contours]
