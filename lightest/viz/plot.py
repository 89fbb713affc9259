"""A small line plot of values over frames, as an RGB image."""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    import numpy.typing as npt

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_MARGIN = (60, 20, 30, 45)  # left, right, top, bottom


def plot_series(
    frames: Sequence[int],
    series: Mapping[str, tuple[Sequence[float], tuple[int, int, int]]],
    *,
    title: str,
    y_range: tuple[float, float] = (0.0, 1.0),
    size: tuple[int, int] = (900, 420),
) -> npt.NDArray[np.uint8]:
    """Plot each named series (values per frame, NaN = absent; RGB color) against ``frames``.

    Returns (H, W, 3) uint8 RGB with axes, ticks, a legend and ``title``.
    """
    width, height = size
    left, right, top, bottom = _MARGIN
    image = np.full((height, width, 3), 255, dtype=np.uint8)
    x0, x1 = (min(frames), max(frames)) if frames else (0, 1)
    x1 = max(x1, x0 + 1)
    y0, y1 = y_range

    def to_px(x: float, y: float) -> tuple[int, int]:
        px = left + (x - x0) / (x1 - x0) * (width - left - right)
        py = height - bottom - (y - y0) / (y1 - y0) * (height - top - bottom)
        return round(px), round(py)

    grey = (200, 200, 200)
    for tick in np.linspace(y0, y1, 6):
        a, b = to_px(x0, tick), to_px(x1, tick)
        cv2.line(image, a, b, grey, 1)
        cv2.putText(image, f"{tick:.1f}", (8, a[1] + 4), _FONT, 0.4, (60, 60, 60), 1, cv2.LINE_AA)
    for tick in np.linspace(x0, x1, 6):
        px, py = to_px(tick, y0)
        cv2.line(image, (px, py), (px, py + 5), (60, 60, 60), 1)
        label = f"{tick:.0f}"
        cv2.putText(image, label, (px - 8, py + 20), _FONT, 0.4, (60, 60, 60), 1, cv2.LINE_AA)
    cv2.rectangle(image, to_px(x0, y1), to_px(x1, y0), (60, 60, 60), 1)
    cv2.putText(
        image, "frame", (width // 2 - 20, height - 8), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA
    )
    cv2.putText(image, title, (left, 20), _FONT, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    for row, (name, (values, rgb)) in enumerate(series.items()):
        points = [
            to_px(x, min(max(y, y0), y1))
            for x, y in zip(frames, values, strict=True)
            if np.isfinite(y)
        ]
        for a, b in itertools.pairwise(points):
            cv2.line(image, a, b, rgb, 2, cv2.LINE_AA)
        for p in points:
            cv2.circle(image, p, 2, rgb, -1, cv2.LINE_AA)
        lx, ly = width - right - 150, top + 18 * row + 8
        cv2.line(image, (lx, ly), (lx + 20, ly), rgb, 3)
        cv2.putText(image, name, (lx + 26, ly + 4), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return image
