"""What every format reader provides: calibration plus two time-ordered image streams.

A reader decodes its container and nothing more; pairing color with depth and registering
depth into the color camera is done once, for every format, by :class:`Recording`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator
    from pathlib import Path

    import numpy.typing as npt

    from lightest.interfaces import Extrinsics, Intrinsics


class StampedImage(NamedTuple):
    """One decoded image: color (H, W, 3) uint8 RGB, or depth (H, W) uint16 units / float32 m."""

    timestamp: float
    image: npt.NDArray[Any]


@dataclass(frozen=True)
class StreamInfo:
    """Static facts about one stream, as the recording states them."""

    name: str
    encoding: str
    intrinsics: Intrinsics
    count: int
    fps: float | None = None
    topic: str | None = None


@dataclass(frozen=True)
class SourceInfo:
    """Calibration and stream descriptions of a recording, read before any frame."""

    format: str
    color: StreamInfo
    depth: StreamInfo
    depth_to_color: Extrinsics
    #: Metres per raw depth unit (1.0 for float32 metres).
    depth_units: float
    #: True when depth is already in the color camera (same intrinsics, identity extrinsics).
    depth_registered: bool = False
    device: dict[str, Any] = field(default_factory=dict)


class Source(Protocol):
    """A format reader. Streams are lazy: memory stays bounded whatever the length."""

    path: Path
    info: SourceInfo

    def color_images(self) -> Iterator[StampedImage]:
        """Color images in timestamp order (all of them, including reference frames)."""
        ...

    def depth_images(self) -> Iterator[StampedImage]:
        """Depth images in timestamp order, raw (multiply by ``info.depth_units``)."""
        ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class RecordingContent:
    """What a writer stores: calibration plus (color, depth) pairs in time order.

    Color is (H, W, 3) uint8 RGB; depth is raw (H, W) uint16 in the depth camera, in
    ``info.depth_units`` metres per unit. ``frames`` may be a one-pass generator.
    """

    info: SourceInfo
    frames: Iterable[tuple[StampedImage, StampedImage]]
