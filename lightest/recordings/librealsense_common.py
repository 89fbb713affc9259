"""What librealsense's ROS1 (``.bag``, SDK <= 2.54) and ROS2 (``.db3``, SDK 2.55+) files share.

Both name every topic after device, sensor and stream (``/device_0/sensor_<s>/<Stream>_<i>/``),
state per stream the extrinsics from a reference group to the stream (``tf/<g>`` in ROS1,
``tf/ref_<g>`` in ROS2: ``p_stream = R p_reference + t``), keep the depth scale as the
``Depth_Units`` option of the depth sensor, and store calibration as float32 (the value a
reader reports is the float64 of that float32, as librealsense's playback does).
"""

from __future__ import annotations

import re
import struct
import weakref
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings.codecs import ImageDecodeError
from lightest.recordings.errors import RecordingError
from lightest.recordings.source import SourceInfo, StreamInfo

if TYPE_CHECKING:
    from collections.abc import Generator, Iterable, Iterator
    from pathlib import Path

    import numpy.typing as npt

    from lightest.recordings.source import StampedImage

COLOR, DEPTH = "Color", "Depth"
DEFAULT_DEPTH_UNITS = 0.001
#: librealsense versions its file layout; both 2.54 (ROS1) and 2.59 (ROS2) write 4.
FILE_VERSION = 4
#: The reference group our writers put both streams in (the depth stream is its origin).
REFERENCE_GROUP = 1
#: Message time (ns after the recording start) of the first frame; static information sits
#: at 0 (ROS2) or 1 (ROS1: rosbag refuses time 0), so it always comes first.
FIRST_FRAME_NS = 2
DEPTH_SENSOR, COLOR_SENSOR = "Stereo Module", "RGB Camera"

_STREAM_TOPIC = re.compile(r"^/device_0/sensor_(\d+)/([A-Za-z]+)_(\d+)/")
_OPTION_TOPIC = re.compile(r"^/device_0/sensor_(\d+)/option/([^/]+)/value$")

#: What goes wrong inside a malformed file, below the container libraries' own error types.
MALFORMED: tuple[type[Exception], ...] = (
    RecordingError,
    ImageDecodeError,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    AssertionError,
    OverflowError,
    struct.error,
    EOFError,
    OSError,
    RuntimeError,
    MemoryError,
)


class OpenStreams:
    """The image iterators a source handed out: they hold file handles and cursors, so the
    source closes them when it is closed."""

    def __init__(self) -> None:
        self._open: weakref.WeakSet[Generator[StampedImage, None, None]] = weakref.WeakSet()

    def track(
        self, stream: Generator[StampedImage, None, None]
    ) -> Generator[StampedImage, None, None]:
        self._open.add(stream)
        return stream

    def close(self) -> None:
        for stream in list(self._open):
            stream.close()


class StreamId(NamedTuple):
    """Where a stream's topics live: ``/device_0/sensor_<sensor>/<name>_<number>``."""

    sensor: int
    name: str
    number: int

    @property
    def prefix(self) -> str:
        return f"/device_0/sensor_{self.sensor}/{self.name}_{self.number}"


@dataclass(frozen=True)
class StreamFacts:
    """What one file states about a stream, in either layout."""

    stream: StreamId
    topic: str
    encoding: str
    intrinsics: Intrinsics
    count: int
    fps: float | None
    #: Reference group name and the transform reference -> stream; None when not stated.
    extrinsics: tuple[str, Extrinsics] | None


def stream_of(topic: str) -> StreamId | None:
    match = _STREAM_TOPIC.match(topic)
    if match is None:
        return None
    return StreamId(int(match[1]), match[2], int(match[3]))


def option_of(topic: str) -> tuple[int, str] | None:
    """``(sensor, option name)`` of an option value topic."""
    match = _OPTION_TOPIC.match(topic)
    return None if match is None else (int(match[1]), match[2])


def pick_streams(
    path: Path, topics: Iterable[str], image_topics: tuple[str, ...]
) -> dict[str, tuple[StreamId, str]]:
    """The color and depth stream of a file and their image topic (the first of
    ``image_topics`` under the stream among ``topics``, those with messages); the lowest
    sensor and stream number win."""
    topics = set(topics)
    streams = sorted(
        {s for s in map(stream_of, topics) if s is not None and s.name in (COLOR, DEPTH)}
    )
    found: dict[str, tuple[StreamId, str]] = {}
    for stream in streams:
        for suffix in image_topics:
            topic = f"{stream.prefix}/{suffix}"
            if stream.name not in found and topic in topics:
                found[stream.name] = (stream, topic)
    for name in (COLOR, DEPTH):
        if name not in found:
            raise RecordingError(path, f"librealsense recording has no {name.lower()} stream")
    return found


def float32(value: float) -> float:
    """The float64 of the float32 librealsense keeps ``value`` as."""
    return float(np.float32(value))


def as_float32(intrinsics: Intrinsics) -> Intrinsics:
    return Intrinsics(
        width=intrinsics.width,
        height=intrinsics.height,
        fx=float32(intrinsics.fx),
        fy=float32(intrinsics.fy),
        cx=float32(intrinsics.cx),
        cy=float32(intrinsics.cy),
        model=intrinsics.model,
        coeffs=tuple(float32(c) for c in intrinsics.coeffs),  # type: ignore[arg-type]
    )


def depth_units_value(value: float) -> float:
    """Depth units as set (0.001, not 0.0010000000474974513): the shortest float32 decimal."""
    units = float(str(np.float32(value)))
    if not (np.isfinite(units) and units > 0):
        msg = f"depth units {value!r} are not a positive number"
        raise ValueError(msg)
    return units


def model_name(model: str) -> str:
    """librealsense's display name of a distortion model (``Inverse Brown Conrady``)."""
    return model.replace("_", " ").title()


def rotation_from_quaternion(x: float, y: float, z: float, w: float) -> npt.NDArray[np.float64]:
    """Rotation matrix of a (normalized) quaternion."""
    q = np.array([x, y, z, w], dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not (np.isfinite(norm) and norm > 0):
        msg = "extrinsics quaternion is zero or not finite"
        raise ValueError(msg)
    x, y, z, w = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_rotation(rotation: npt.NDArray[np.floating]) -> tuple[float, ...]:
    """``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix (Shepperd's method)."""
    m = np.asarray(rotation, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    diagonal = [m[0, 0], m[1, 1], m[2, 2]]
    if trace >= max(diagonal):
        w = np.sqrt(1 + trace) / 2
        q = [
            (m[2, 1] - m[1, 2]) / (4 * w),
            (m[0, 2] - m[2, 0]) / (4 * w),
            (m[1, 0] - m[0, 1]) / (4 * w),
            w,
        ]
    else:
        i = int(np.argmax(diagonal))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1 + m[i, i] - m[j, j] - m[k, k]) * 2
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    if q[3] < 0:
        q = [-c for c in q]
    return tuple(float(c) for c in q)


def check_extrinsics(extrinsics: Extrinsics) -> Extrinsics:
    """Reject transforms that are not finite rotations (a corrupt file)."""
    rotation, translation = extrinsics.rotation, extrinsics.translation
    if not (np.all(np.isfinite(rotation)) and np.all(np.isfinite(translation))):
        msg = "extrinsics are not finite"
        raise ValueError(msg)
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-4):
        msg = "extrinsics rotation is not orthonormal"
        raise ValueError(msg)
    return extrinsics


def build_info(
    path: Path,
    fmt: str,
    color: StreamFacts,
    depth: StreamFacts,
    *,
    depth_units: float,
    device: dict[str, str],
) -> SourceInfo:
    """SourceInfo from the facts of the two streams: depth->color through their reference."""
    if color.extrinsics is None or depth.extrinsics is None:
        raise RecordingError(path, "librealsense recording states no depth-to-color extrinsics")
    (color_group, reference_to_color), (depth_group, reference_to_depth) = (
        color.extrinsics,
        depth.extrinsics,
    )
    if color_group != depth_group:
        raise RecordingError(
            path,
            f"depth and color extrinsics have different references ({depth_group}, {color_group})",
        )
    depth_to_color = reference_to_color.compose(reference_to_depth.inverse())
    infos = {
        name: StreamInfo(
            name=facts.stream.name,
            encoding=facts.encoding,
            intrinsics=facts.intrinsics,
            count=facts.count,
            fps=facts.fps,
            topic=facts.topic,
        )
        for name, facts in ((COLOR, color), (DEPTH, depth))
    }
    return SourceInfo(
        format=fmt,
        color=infos[COLOR],
        depth=infos[DEPTH],
        depth_to_color=depth_to_color,
        depth_units=depth_units,
        depth_registered=depth_to_color.is_identity and depth.intrinsics == color.intrinsics,
        device=device,
    )


def check_image(image: npt.NDArray[np.generic], facts: StreamInfo, *, depth: bool) -> None:
    """A decoded frame must have the size (and kind) its camera_info states."""
    intr = facts.intrinsics
    expected = (intr.height, intr.width) if depth else (intr.height, intr.width, 3)
    if image.shape != expected:
        msg = f"{facts.name} image is {image.shape}, camera_info says {expected}"
        raise ImageDecodeError(msg)


@contextmanager
def malformed_is_recording_error(
    path: Path, what: str, *, errors: tuple[type[BaseException], ...] = ()
) -> Iterator[None]:
    """Turn any failure of a malformed file (``MALFORMED`` and the container library's
    ``errors``) into a one-line RecordingError naming it."""
    try:
        yield
    except RecordingError:
        raise
    except (*MALFORMED, *errors) as err:
        problem = " ".join(str(err).split()) or type(err).__name__
        raise RecordingError(path, f"{what}: {problem}") from err


def reference_to_stream(stream: StreamId, *, depth_to_color: Extrinsics) -> Extrinsics:
    """What our writers state for a stream: the depth stream is the reference's origin."""
    return depth_to_color if stream.name == COLOR else Extrinsics()


def sensor_options(stream: StreamId, *, depth_units: float) -> list[tuple[str, float, str]]:
    """``(option, value, description)`` our writers give a stream's sensor. The SDK records
    every sensor's options; 2.59's reader crashes on a sensor that has none."""
    options = [("Frames_Queue_Size", 16.0, "Max number of frames you can hold at a given time")]
    if stream.name == DEPTH:
        options.append(
            ("Depth_Units", depth_units, "Number of meters represented by a single depth unit")
        )
    return options


def writer_streams() -> dict[str, StreamId]:
    """The sensors and streams our writers lay out, as librealsense names a D400's."""
    return {DEPTH: StreamId(0, DEPTH, 0), COLOR: StreamId(1, COLOR, 0)}


def message_time_ns(timestamp: float, origin: float) -> int:
    """Message time of a frame: ns after the first frame, from FIRST_FRAME_NS on."""
    return FIRST_FRAME_NS + max(round((timestamp - origin) * 1e9), 0)


def check_frame(
    color: npt.NDArray[np.generic], depth: npt.NDArray[np.generic], info: SourceInfo
) -> None:
    """Writers store rgb8 color and z16 depth of the sizes the calibration states."""
    for image, stream, dtype, is_depth in (
        (color, info.color, np.uint8, False),
        (depth, info.depth, np.uint16, True),
    ):
        if image.dtype != dtype:
            msg = f"{stream.name} frames must be {np.dtype(dtype).name}, not {image.dtype}"
            raise ValueError(msg)
        check_image(image, stream, depth=is_depth)
