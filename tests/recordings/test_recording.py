"""The format-independent recording: each color frame with the depth nearest in time, streams
read lazily."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import Recording, SourceInfo, StampedImage, StreamInfo

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

CAMERA = Intrinsics(2, 2, 2.0, 2.0, 0.5, 0.5)


class FakeSource:
    """A source of 2x2 images: color ``i`` and raw depth ``i + 1`` mm, at the given stamps."""

    path = Path("fake")

    def __init__(self, color_stamps: Iterable[float], depth_stamps: Iterable[float]) -> None:
        self.info = SourceInfo(
            format="fake",
            color=StreamInfo("color", "rgb8", CAMERA, 0, 30.0),
            depth=StreamInfo("depth", "z16", CAMERA, 0, 30.0),
            depth_to_color=Extrinsics(),
            depth_units=0.001,
        )
        self.color_stamps, self.depth_stamps = color_stamps, depth_stamps
        self.read: list[float] = []

    def color_images(self) -> Iterator[StampedImage]:
        for i, t in enumerate(self.color_stamps):
            self.read.append(t)
            yield StampedImage(t, np.full((2, 2, 3), i, dtype=np.uint8))

    def depth_images(self) -> Iterator[StampedImage]:
        for i, t in enumerate(self.depth_stamps):
            yield StampedImage(t, np.full((2, 2), i + 1, dtype=np.uint16))

    def close(self) -> None:
        pass


def _depth_ids(recording: Recording, **options: int) -> list[int | None]:
    """Which depth image each frame got (None: all-NaN, no depth near enough)."""
    return [
        None if math.isnan(f.depth[0, 0]) else round(float(f.depth[0, 0]) * 1000) - 1
        for f in recording.frames(**options)
    ]


def test_nearest_depth_within_half_a_frame_period() -> None:
    colors = [0.0, 0.0333, 0.0667, 0.1, 0.1333, 0.2]
    recording = Recording(FakeSource(colors, [0.004, 0.037, 0.071, 0.2]))
    # At 30 fps, 0.1 and 0.1333 have no depth within 16.7 ms; 0.2 matches exactly.
    assert _depth_ids(recording) == [0, 1, 2, None, None, 3]
    assert _depth_ids(recording, start=2, stop=5) == [2, None, None]
    frames = list(recording.frames(start=4))
    assert [(f.index, f.timestamp, int(f.color[0, 0, 0])) for f in frames] == [
        (4, 0.1333, 4),
        (5, 0.2, 5),
    ]


def test_streams_are_read_lazily() -> None:
    source = FakeSource(itertools.count(0.0, 1 / 30), itertools.count(0.001, 1 / 30))
    recording = Recording(source)
    # Endless streams: frames stops after what was asked, a few prefetched frames ahead.
    assert _depth_ids(recording, stop=3) == [0, 1, 2]
    assert len(source.read) < 10
