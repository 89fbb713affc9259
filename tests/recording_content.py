"""Helpers shared by the recording tests of several formats: content builders for writer
round trips, reading a recording whole, what librealsense's playback reported."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lightest.interfaces import Intrinsics
from lightest.recordings import SourceInfo, StampedImage, StreamInfo, open_source

if TYPE_CHECKING:
    from pathlib import Path

    from lightest.interfaces import Extrinsics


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


def read_all(path: Path) -> tuple[list[StampedImage], list[StampedImage]]:
    """Every color and depth image of a recording, raw (no pairing, no registration)."""
    source = open_source(path)
    try:
        return list(source.color_images()), list(source.depth_images())
    finally:
        source.close()


def played_intrinsics(expected: np.lib.npyio.NpzFile, stream: str) -> Intrinsics:
    """The intrinsics librealsense's playback reported, as tools/realsense saved them."""
    (width, height), (fx, fy, cx, cy) = expected[f"{stream}_size"], expected[f"{stream}_k"]
    return Intrinsics(
        width=int(width),
        height=int(height),
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        model=str(expected[f"{stream}_model"]),
        coeffs=tuple(expected[f"{stream}_coeffs"]),
    )
