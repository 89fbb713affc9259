"""Content builders shared by the writer round-trip tests of several recording formats."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lightest.recordings import SourceInfo, StampedImage, StreamInfo

if TYPE_CHECKING:
    from lightest.interfaces import Extrinsics, Intrinsics


def random_content(
    color: Intrinsics,
    depth: Intrinsics,
    depth_to_color: Extrinsics,
    *,
    frames: int,
    fps: float,
    start: float,
    depth_units: float,
    serial: str,
    seed: int,
    color_lag: float,
) -> tuple[SourceInfo, list[tuple[StampedImage, StampedImage]]]:
    """Calibration plus ``frames`` (color, raw depth) pairs of random pixels; color lags
    depth by ``color_lag`` seconds, as unsynchronized sensors do."""
    info = SourceInfo(
        format="synthetic",
        color=StreamInfo("color", "rgb8", color, frames, fps),
        depth=StreamInfo("depth", "z16", depth, frames, fps),
        depth_to_color=depth_to_color,
        depth_units=depth_units,
        device={"Serial Number": serial},
    )
    rng = np.random.default_rng(seed)
    pairs = [
        (
            StampedImage(
                start + i / fps + color_lag,
                rng.integers(0, 256, (color.height, color.width, 3), dtype=np.uint8),
            ),
            StampedImage(
                start + i / fps,
                rng.integers(0, 2**16, (depth.height, depth.width), dtype=np.uint16),
            ),
        )
        for i in range(frames)
    ]
    return info, pairs
