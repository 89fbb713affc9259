"""Generic ROS1 and ROS2 RGB-D bags: sensor_msgs Image/CompressedImage with CameraInfo and tf.

Any driver's layout is read (``realsense_camera``, ``realsense2_camera``, openni, ...): the
color and depth topics are recognised from their encodings and names, each image topic's
calibration is its sibling ``camera_info``, and the depth-to-color extrinsics are chained
through the tf tree between the two images' frames.
"""

from __future__ import annotations

import struct
import weakref
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, NamedTuple

import apsw
import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as Reader1Error
from rosbags.rosbag2 import ReaderError as Reader2Error
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, TypesysError, get_typestore

from lightest.recordings.codecs import ImageDecodeError
from lightest.recordings.errors import RecordingError
from lightest.recordings.folders import measured_fps
from lightest.recordings.ros_images import (
    COMPRESSED_DEPTH_HEADER,
    decode_compressed,
    decode_raw,
    image_size,
)
from lightest.recordings.ros_tf import depth_to_color_from_tf
from lightest.recordings.ros_topics import (
    DEPTH_UNITS,
    Topic,
    camera_info_topic,
    choose_topic,
    first_messages,
    image_topics,
    read_camera_info,
    topic_connections,
)
from lightest.recordings.source import SourceInfo, StampedImage, StreamInfo

if TYPE_CHECKING:
    from collections.abc import Generator, Iterator
    from pathlib import Path

    import numpy.typing as npt

#: Header stamps read at open to measure each stream's frame rate.
FPS_SAMPLES = 8

#: Whatever rosbags and its storage back ends raise on a corrupt or truncated bag.
_BAG_ERRORS = (
    AnyReaderError,
    Reader1Error,
    Reader2Error,
    SerdeError,
    TypesysError,
    apsw.Error,
    OSError,
    EOFError,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    AttributeError,
    AssertionError,
    struct.error,
    UnicodeDecodeError,
    RuntimeError,
)


class _Stream(NamedTuple):
    """A chosen topic with what its first image showed."""

    topic: Topic
    kind: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]


def open_ros_bag(
    path: Path, *, color_topic: str | None = None, depth_topic: str | None = None
) -> RosBagSource:
    """A generic ROS1 ``.bag`` or ROS2 bag (folder, ``.db3`` or ``.mcap``), read-only.

    ``color_topic`` / ``depth_topic`` override the auto-detected image topics.
    """
    bag = _bag_path(path)
    with _reading(path), _open_reader(bag) as reader:
        topics = image_topics(reader)
        color = choose_topic(path, topics, color_topic, "color")
        depth = choose_topic(path, topics, depth_topic, "depth")
        color_stream, color_info = _stream(path, reader, color, "color", None)
        depth_stream, depth_info = _stream(path, reader, depth, "depth", color_info)
        depth_to_color, registered = depth_to_color_from_tf(path, reader, color, depth)
        info = SourceInfo(
            format="ros1" if bag.suffix == ".bag" else "ros2",
            color=color_info,
            depth=depth_info,
            depth_to_color=depth_to_color,
            depth_units=DEPTH_UNITS["32fc1" if depth_stream.dtype == np.float32 else "16uc1"],
            depth_registered=registered,
        )
    return RosBagSource(path, bag, info, color_stream, depth_stream)


class RosBagSource:
    """Streams the chosen color and depth topics; each stream reads through its own reader.
    A corrupt image raises :class:`RecordingError` naming its topic and frame index."""

    def __init__(
        self, path: Path, bag: Path, info: SourceInfo, color: _Stream, depth: _Stream
    ) -> None:
        self.path = path
        self.info = info
        self._bag = bag
        self._color = color
        self._depth = depth
        self._streams: weakref.WeakSet[Generator[StampedImage, None, None]] = weakref.WeakSet()

    def color_images(self) -> Iterator[StampedImage]:
        return self._images(self._color)

    def depth_images(self) -> Iterator[StampedImage]:
        return self._images(self._depth)

    def _images(self, stream: _Stream) -> Iterator[StampedImage]:
        images = self._read(stream)
        self._streams.add(images)
        return images

    def _read(self, stream: _Stream) -> Generator[StampedImage, None, None]:
        with _reading(self.path), _open_reader(self._bag) as reader:
            connections = topic_connections(reader, stream.topic.name)
            messages = reader.messages(connections=connections)
            for index, (connection, bag_ns, raw) in enumerate(messages):
                message = reader.deserialize(raw, connection.msgtype)
                image = _decode(self.path, stream.topic, stream.kind, message, frame=index)
                if image.shape != stream.shape or image.dtype != stream.dtype:
                    problem = (
                        f"{stream.topic.name}: image {image_size(image)} {image.dtype} differs "
                        f"from the first one ({image_size(stream)} {stream.dtype})"
                    )
                    raise RecordingError(self.path, problem)
                yield StampedImage(_stamp(message, bag_ns), image)

    def close(self) -> None:
        for images in list(self._streams):
            images.close()


@contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Turns every failure of the bag libraries into a one-line :class:`RecordingError`."""
    try:
        yield
    except RecordingError:
        raise
    except _BAG_ERRORS as err:
        detail = " ".join(str(err).split())[:200] or type(err).__name__
        raise RecordingError(path, f"corrupt or unreadable bag ({detail})") from err


def _bag_path(path: Path) -> Path:
    """The bag rosbags opens: a ROS1 file, a ROS2 folder with metadata.yaml, or its storage
    file. rosbags tells ROS1 from ROS2 by the suffix, so a file must have the right one."""
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return path
        files = sorted([*path.glob("*.bag"), *path.glob("*.db3"), *path.glob("*.mcap")])
        if len(files) != 1:
            raise RecordingError(path, "folder has no metadata.yaml and not exactly one bag file")
        return files[0]
    if path.suffix not in (".bag", ".db3", ".mcap"):
        raise RecordingError(path, "a bag file must be named *.bag (ROS1), *.db3 or *.mcap (ROS2)")
    return path


@contextmanager
def _open_reader(bag: Path) -> Iterator[AnyReader]:
    # ROS2 .db3 files of older distros hold no message definitions: fall back to Humble's.
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        yield reader


def _stream(
    path: Path, reader: AnyReader, topic: Topic, kind: str, color: StreamInfo | None
) -> tuple[_Stream, StreamInfo]:
    """Decodes the first image and reads the topic's camera_info. Registered depth with no
    camera_info of its own uses the color calibration."""
    first = first_messages(reader, topic.name, FPS_SAMPLES)
    image = _decode(path, topic, kind, first[0][1])
    height, width = image.shape[:2]
    calibration = read_camera_info(path, reader, topic.name)
    if calibration is None:
        if color is None or not topic.registered:
            raise RecordingError(path, f"{topic.name}: no {camera_info_topic(topic.name)}")
        calibration = color.intrinsics
    if (calibration.width, calibration.height) != (width, height):
        problem = (
            f"{topic.name}: images are {width}x{height} but the camera_info says "
            f"{calibration.width}x{calibration.height}"
        )
        raise RecordingError(path, problem)
    info = StreamInfo(
        name=kind,
        encoding=topic.encoding,
        intrinsics=calibration,
        count=topic.count,
        fps=measured_fps([_stamp(message, bag_ns) for bag_ns, message in first]),
        topic=topic.name,
    )
    return _Stream(topic, kind, image.shape, image.dtype), info


def _decode(
    path: Path, topic: Topic, kind: str, message: Any, *, frame: int | None = None
) -> npt.NDArray[Any]:
    """One message as color (H, W, 3) uint8 RGB or depth (H, W) uint16 mm / float32 m; an
    error names the ``frame`` (the message's index in its topic) where one is given."""
    try:
        if topic.compressed:
            image = _decode_compressed(message.format, message.data)
        else:
            image = decode_raw(
                message.encoding,
                message.width,
                message.height,
                message.step,
                message.data,
                big_endian=bool(message.is_bigendian),
            )
    except ImageDecodeError as err:
        where = topic.name if frame is None else f"{topic.name}: frame {frame}"
        raise RecordingError(path, f"{where}: {err}") from err
    if kind == "color":
        if image.dtype != np.uint8:
            raise RecordingError(path, f"{topic.name}: {image.dtype} color is not supported")
        if image.ndim == 2:
            image = np.repeat(image[..., None], 3, axis=2)
    elif image.ndim != 2 or image.dtype not in (np.uint16, np.float32):
        problem = f"{topic.name}: depth must be one 16-bit or float channel, not {image.dtype}"
        raise RecordingError(path, f"{problem} x {1 if image.ndim == 2 else image.shape[2]}")
    return image


def _decode_compressed(fmt: str, data: npt.NDArray[np.uint8]) -> npt.NDArray[Any]:
    """compressed_depth_image_transport stores 32FC1 depth as quantized inverse depth
    ``q = a / z + b`` (``a``, ``b`` in the header), 0 where invalid: decoded to metres."""
    lowered = fmt.lower()
    if "compresseddepth" in lowered and "rvl" in lowered:
        msg = f"unsupported compressedDepth format {fmt!r} (only PNG)"
        raise ImageDecodeError(msg)
    image = decode_compressed(fmt, data)
    if "compresseddepth" not in lowered or not lowered.startswith("32fc1"):
        return image
    a, b = np.frombuffer(bytes(data[4:COMPRESSED_DEPTH_HEADER]), dtype="<f4")
    quantized = image.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        metres = np.where(image > 0, a / (quantized - b), np.nan)
    return metres.astype(np.float32)


def _stamp(message: Any, bag_ns: int) -> float:
    """Header stamp in seconds (exactly ns / 1e9); the bag time when the stamp is unset."""
    stamp = message.header.stamp
    ns = stamp.sec * 1_000_000_000 + stamp.nanosec
    return (ns or bag_ns) / 1e9
