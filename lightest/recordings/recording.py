"""The format-independent recording: pairs color with depth and registers depth to color."""

from __future__ import annotations

import math
import queue
import threading
import weakref
from typing import TYPE_CHECKING, Any, Generic, NamedTuple, TypeVar

import numpy as np

from lightest.interfaces import RGBDFrame
from lightest.recordings.registration import DepthRegistration
from lightest.recordings.source import StampedImage

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

    from lightest.interfaces import Extrinsics, Intrinsics
    from lightest.recordings.source import Source, SourceInfo

T = TypeVar("T")

#: Used when a recording states no frame rate and has too few frames to measure one.
DEFAULT_FPS = 30.0


class Recording:
    """A stream of :class:`RGBDFrame` read lazily from any supported format."""

    def __init__(self, source: Source) -> None:
        self.source = source
        info = source.info
        self._registration = DepthRegistration(
            info.depth.intrinsics,
            info.color.intrinsics,
            info.depth_to_color,
            depth_units=info.depth_units,
        )
        # The frame iterators' decoding threads: an iterator left unfinished by an error or
        # a signal in its consumer (not closed until collected) must not keep reading the
        # source's streams while close() closes them.
        self._prefetches: weakref.WeakSet[_Prefetch[Any]] = weakref.WeakSet()

    @property
    def path(self) -> Path:
        return self.source.path

    @property
    def info(self) -> SourceInfo:
        return self.source.info

    @property
    def format(self) -> str:
        return self.info.format

    @property
    def color_intrinsics(self) -> Intrinsics:
        return self.info.color.intrinsics

    @property
    def depth_intrinsics(self) -> Intrinsics:
        return self.info.depth.intrinsics

    @property
    def depth_to_color(self) -> Extrinsics:
        return self.info.depth_to_color

    @property
    def fps(self) -> float:
        fps = self.info.color.fps
        return float(fps) if fps and fps > 0 else DEFAULT_FPS

    @property
    def duration_s(self) -> float:
        return len(self) / self.fps

    @property
    def metadata(self) -> dict[str, Any]:
        info = self.info
        return {
            "format": info.format,
            "device": dict(info.device),
            "color_stream": info.color.name,
            "depth_stream": info.depth.name,
            "color_encoding": info.color.encoding,
            "depth_encoding": info.depth.encoding,
            "color_topic": info.color.topic,
            "depth_topic": info.depth.topic,
            "depth_units": info.depth_units,
            "depth_registered": info.depth_registered,
            "fps": self.fps,
        }

    def __len__(self) -> int:
        return self.info.color.count

    def register(self, raw_depth: np.ndarray) -> np.ndarray:
        """Raw depth of the depth camera as float32 metres in the color camera."""
        return self._registration(raw_depth)

    def frames(
        self, start: int = 0, stop: int | None = None, *, depth: bool = True
    ) -> Iterator[RGBDFrame]:
        """Color frames ``start..stop-1``, each with the depth nearest in time.

        A color frame with no depth within half a frame period gets an all-NaN depth. Each
        stream is decoded (and depth registered) on its own thread a few frames ahead, so
        the two cores work in parallel; memory stays bounded by the prefetch depth.
        ``depth=False`` skips the depth stream (every frame's depth is all-NaN): the light
        estimator needs only color once its set-up is done, and decoding and registering
        depth it would not read takes a core from it.
        """
        tolerance = 0.5 / self.fps
        colors = self._prefetch(self.source.color_images())
        depths = self._prefetch(self._registered_depths() if depth else iter(()))
        try:
            nearest = _Nearest(iter(depths), tolerance)
            invalid = None
            for index, color in enumerate(colors):
                if stop is not None and index >= stop:
                    break
                match = nearest.nearest(color.timestamp)
                if index < start:
                    continue
                if match is None:
                    if invalid is None:
                        h, w = color.image.shape[:2]
                        invalid = np.full((h, w), np.nan, dtype=np.float32)
                    frame_depth = invalid
                else:
                    frame_depth = match.image
                yield RGBDFrame(
                    index=index, timestamp=color.timestamp, color=color.image, depth=frame_depth
                )
        finally:
            colors.close()
            depths.close()

    def _prefetch(self, items: Iterator[T]) -> _Prefetch[T]:
        prefetch = _Prefetch(items)
        self._prefetches.add(prefetch)  # before its thread starts: a signal may come between
        prefetch.start()
        return prefetch

    def _registered_depths(self) -> Iterator[StampedImage]:
        for depth in self.source.depth_images():
            yield StampedImage(depth.timestamp, self._registration(depth.image))

    def close(self) -> None:
        for prefetch in list(self._prefetches):
            prefetch.close()
        self.source.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Failure(NamedTuple):
    error: BaseException


_END = object()


class _Prefetch(Generic[T]):
    """Runs an iterator on a worker thread (from :meth:`start`), up to ``size`` items ahead.

    Decoding (OpenCV) and registration (numpy) release the GIL, so color and depth advance
    in parallel. A failure in the worker is raised in the consumer; :meth:`close` stops the
    worker, which closes its iterator on its own thread.
    """

    def __init__(self, items: Iterator[T], size: int = 3) -> None:
        self._queue: queue.Queue[object] = queue.Queue(maxsize=size)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(items,), daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self, items: Iterator[T]) -> None:
        try:
            for item in items:
                if not self._put(item):
                    return
            self._put(_END)
        except BaseException as err:  # handed to the consumer, which re-raises it
            self._put(_Failure(err))
        finally:
            close = getattr(items, "close", None)
            if close is not None:
                close()

    def _put(self, item: object) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.05)
            except queue.Full:
                continue
            return True
        return False

    def __iter__(self) -> Iterator[T]:
        while True:
            item = self._queue.get()
            if item is _END:
                return
            if isinstance(item, _Failure):
                raise item.error
            yield item  # type: ignore[misc]

    def close(self) -> None:
        self._stop.set()
        if self._thread.ident is not None:  # started
            self._thread.join()


class _Nearest:
    """Streaming nearest-timestamp lookup over a time-ordered stream (bounded memory)."""

    def __init__(self, stream: Iterator[StampedImage], tolerance: float) -> None:
        self._stream = stream
        self._tolerance = tolerance
        self._previous: StampedImage | None = None
        self._next: StampedImage | None = next(stream, None)

    def nearest(self, timestamp: float) -> StampedImage | None:
        while self._next is not None and self._next.timestamp <= timestamp:
            self._previous, self._next = self._next, next(self._stream, None)
        best, gap = None, math.inf
        for candidate in (self._previous, self._next):
            if candidate is not None and abs(candidate.timestamp - timestamp) < gap:
                best, gap = candidate, abs(candidate.timestamp - timestamp)
        return best if gap <= self._tolerance else None
