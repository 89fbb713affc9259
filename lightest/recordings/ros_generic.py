"""Generic ROS1 and ROS2 RGB-D bags: sensor_msgs Image/CompressedImage with CameraInfo and tf.

Any driver's layout is read (``realsense_camera``, ``realsense2_camera``, openni, ...): the
color and depth topics are recognised from their encodings and names, each image topic's
calibration is its sibling ``camera_info``, and the depth-to-color extrinsics are chained
through the tf tree between the two images' frames.
"""

from __future__ import annotations

import logging
import struct
import weakref
from contextlib import closing, contextmanager
from dataclasses import dataclass, replace
from itertools import islice
from typing import TYPE_CHECKING, Any, NamedTuple

import apsw
import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as Reader1Error
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import ReaderError as Reader2Error
from rosbags.rosbag2 import Writer as Writer2
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from lightest.atomic import atomic_path
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings.errors import RecordingError
from lightest.recordings.folders import measured_fps, quantize_depth
from lightest.recordings.ros_images import (
    COMPRESSED_DEPTH_HEADER,
    ImageDecodeError,
    decode_compressed,
    decode_raw,
    intrinsics_from_camera_info,
)
from lightest.recordings.source import SourceInfo, StampedImage, StreamInfo

if TYPE_CHECKING:
    from collections.abc import Generator, Iterable, Iterator
    from pathlib import Path

    import numpy.typing as npt
    from rosbags.interfaces import Connection

    from lightest.recordings.source import RecordingContent

log = logging.getLogger(__name__)

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF_MESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms"
#: Static transforms first: they are complete after a few messages, /tf may be long.
TF_TOPICS = ("/tf_static", "/tf")

#: Raw depth encodings (REP 118: 16-bit millimetres, float metres) and their metres per unit.
DEPTH_UNITS = {"16uc1": 0.001, "mono16": 0.001, "z16": 0.001, "32fc1": 1.0}
COLOR_ENCODINGS = frozenset({"rgb8", "bgr8", "rgba8", "bgra8", "8uc3", "rgb", "bgr"})
#: Depth topics already in the color camera (realsense2_camera, openni).
REGISTERED_MARKERS = ("aligned_depth_to_color", "depth_registered")
#: image_transport sub-topics: ``.../image_raw/compressed`` belongs to ``.../image_raw``.
TRANSPORTS = frozenset({"compressed", "compressedDepth", "theora"})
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


@dataclass(frozen=True)
class _Topic:
    """An image topic as its first message describes it."""

    name: str
    compressed: bool
    #: ``Image.encoding``, or ``CompressedImage.format`` (e.g. ``16UC1; compressedDepth``).
    encoding: str
    frame_id: str
    count: int

    @property
    def kind(self) -> str:
        """``color``, ``depth`` or ``other`` (infrared, colorized depth, ...)."""
        name = self.name.lower()
        original = self.encoding.split(";")[0].strip().lower()
        if "compresseddepth" in self.encoding.lower() or name.endswith("/compresseddepth"):
            return "depth"
        if original in DEPTH_UNITS:
            return "depth"
        if self.compressed and original not in COLOR_ENCODINGS:
            return "depth" if "depth" in name else "color"
        return "color" if original in COLOR_ENCODINGS and "depth" not in name else "other"

    @property
    def registered(self) -> bool:
        return any(marker in self.name for marker in REGISTERED_MARKERS)

    def rank(self) -> tuple[bool, bool, bool, int, str]:
        """Sort key, best first: registered depth, named cameras, raw before compressed,
        the most messages."""
        name = self.name.lower()
        named = any(word in name for word in ("depth", "color", "rgb"))
        return (not self.registered, not named, self.compressed, -self.count, self.name)

    def describe(self) -> str:
        return f"{self.name} ({self.encoding or 'no encoding'})"


class _Stream(NamedTuple):
    """A chosen topic with what its first image showed."""

    topic: _Topic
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
        topics = _image_topics(reader)
        color = _choose(path, topics, color_topic, "color")
        depth = _choose(path, topics, depth_topic, "depth")
        color_stream, color_info = _stream(path, reader, color, "color", None)
        depth_stream, depth_info = _stream(path, reader, depth, "depth", color_info)
        depth_to_color, registered = _depth_to_color(path, reader, color, depth)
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
    """Streams the chosen color and depth topics; each stream reads through its own reader."""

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
            connections = _connections(reader, stream.topic.name)
            for connection, bag_ns, raw in reader.messages(connections=connections):
                message = reader.deserialize(raw, connection.msgtype)
                image = _decode(self.path, stream.topic, stream.kind, message)
                if image.shape != stream.shape or image.dtype != stream.dtype:
                    problem = (
                        f"{stream.topic.name}: image {_size(image)} {image.dtype} differs from "
                        f"the first one ({_size(stream)} {stream.dtype})"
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


def _connections(reader: AnyReader, topic: str) -> list[Connection]:
    return [c for c in reader.connections if c.topic == topic]


def _first(reader: AnyReader, topic: str, count: int) -> list[tuple[int, Any]]:
    """The first ``count`` (bag time ns, message) pairs of a topic."""
    connections = _connections(reader, topic)
    with closing(reader.messages(connections=connections)) as messages:
        return [
            (bag_ns, reader.deserialize(raw, connection.msgtype))
            for connection, bag_ns, raw in islice(messages, count)
        ]


def _image_topics(reader: AnyReader) -> list[_Topic]:
    topics = []
    for name, info in reader.topics.items():
        if info.msgtype not in (IMAGE, COMPRESSED_IMAGE) or not info.msgcount:
            continue
        first = _first(reader, name, 1)
        if not first:
            continue
        message = first[0][1]
        compressed = info.msgtype == COMPRESSED_IMAGE
        topics.append(
            _Topic(
                name=name,
                compressed=compressed,
                encoding=message.format if compressed else message.encoding,
                frame_id=_frame(message.header.frame_id),
                count=info.msgcount,
            )
        )
    return topics


def _choose(path: Path, topics: list[_Topic], wanted: str | None, kind: str) -> _Topic:
    available = ", ".join(t.describe() for t in topics) or "none"
    if wanted is not None:
        name = "/" + wanted.lstrip("/")
        for topic in topics:
            if topic.name in (wanted, name):
                # Explicit topics of no recognised kind (infrared, ...) get their chance.
                if topic.kind in ("color", "depth") and topic.kind != kind:
                    problem = f"{topic.describe()} holds {topic.kind}, not {kind} images"
                    raise RecordingError(path, problem)
                return topic
        raise RecordingError(path, f"no image topic {wanted} (image topics: {available})")
    candidates = [t for t in topics if t.kind == kind]
    if not candidates:
        problem = f"no {kind} image topic; name one with --{kind}-topic (image topics: {available})"
        raise RecordingError(path, problem)
    return min(candidates, key=_Topic.rank)


def _stream(
    path: Path, reader: AnyReader, topic: _Topic, kind: str, color: StreamInfo | None
) -> tuple[_Stream, StreamInfo]:
    """Decodes the first image and reads the topic's camera_info. Registered depth with no
    camera_info of its own uses the color calibration."""
    first = _first(reader, topic.name, FPS_SAMPLES)
    image = _decode(path, topic, kind, first[0][1])
    height, width = image.shape[:2]
    calibration = _camera_info(path, reader, topic.name)
    if calibration is None:
        if color is None or not topic.registered:
            raise RecordingError(path, f"{topic.name}: no {_camera_info_topic(topic.name)}")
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


def _camera_info_topic(image_topic: str) -> str:
    """``/camera/color/image_raw[/compressed]`` -> ``/camera/color/camera_info``."""
    base, last = image_topic.rsplit("/", 1)
    if last in TRANSPORTS:
        base = base.rsplit("/", 1)[0]
    return f"{base}/camera_info"


def _camera_info(path: Path, reader: AnyReader, image_topic: str) -> Intrinsics | None:
    name = _camera_info_topic(image_topic)
    info = reader.topics.get(name)
    if info is None or info.msgtype != CAMERA_INFO:
        return None
    first = _first(reader, name, 1)
    if not first:
        return None
    message = first[0][1]
    try:
        intrinsics = intrinsics_from_camera_info(
            message.width,
            message.height,
            _field(message, "k"),
            message.distortion_model,
            _field(message, "d"),
        )
    except ImageDecodeError as err:
        raise RecordingError(path, f"{name}: {err}") from err
    if not intrinsics.distorted and intrinsics.model != "none":
        # Drivers write plumb_bob with zero coefficients for undistorted images.
        intrinsics = replace(intrinsics, model="none")
    return intrinsics


def _field(message: Any, name: str) -> Any:
    """CameraInfo's matrices: ``K``, ``D`` in ROS1 definitions, ``k``, ``d`` in ROS2."""
    return getattr(message, name) if hasattr(message, name) else getattr(message, name.upper())


def _decode(path: Path, topic: _Topic, kind: str, message: Any) -> npt.NDArray[Any]:
    """One message as color (H, W, 3) uint8 RGB or depth (H, W) uint16 mm / float32 m."""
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
        raise RecordingError(path, f"{topic.name}: {err}") from err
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


def _frame(frame_id: str) -> str:
    """tf2 frame names have no leading slash; ROS1 tf allowed one."""
    return frame_id.strip().lstrip("/")


def _size(image: Any) -> str:
    return "x".join(str(n) for n in image.shape[1::-1])


def _depth_to_color(
    path: Path, reader: AnyReader, color: _Topic, depth: _Topic
) -> tuple[Extrinsics, bool]:
    """Depth-optical to color-optical transform from tf, and whether depth is registered."""
    same_frame = color.frame_id == depth.frame_id
    if not same_frame and color.frame_id and depth.frame_id:
        chained = _TfTree(path, reader).transform(depth.frame_id, color.frame_id)
        if chained is not None:
            return chained, depth.registered
    if same_frame or depth.registered:
        return Extrinsics(), True
    log.warning(
        "%s: no tf between %r and %r; assuming identity depth-to-color extrinsics",
        path,
        depth.frame_id,
        color.frame_id,
    )
    return Extrinsics(), False


class _TfTree:
    """The transforms of /tf_static and /tf, read until two frames are connected."""

    def __init__(self, path: Path, reader: AnyReader) -> None:
        self._path = path
        self._reader = reader
        #: frame -> {neighbour: transform taking frame's points to neighbour's}
        self._edges: dict[str, dict[str, Extrinsics]] = {}

    def transform(self, source: str, target: str) -> Extrinsics | None:
        """Maps points of ``source`` to ``target`` through any chain of tf edges."""
        for topic in TF_TOPICS:
            info = self._reader.topics.get(topic)
            if info is None or info.msgtype != TF_MESSAGE:
                continue
            connections = _connections(self._reader, topic)
            with closing(self._reader.messages(connections=connections)) as messages:
                for connection, _, raw in messages:
                    self._add(self._reader.deserialize(raw, connection.msgtype))
                    # /tf_static is read whole (latched copies may repeat); /tf until found.
                    dynamic = topic != "/tf_static"
                    if dynamic and (found := self._search(source, target)) is not None:
                        return found
            if (found := self._search(source, target)) is not None:
                return found
        return None

    def _add(self, message: Any) -> None:
        for stamped in message.transforms:
            parent, child = _frame(stamped.header.frame_id), _frame(stamped.child_frame_id)
            if child in self._edges.get(parent, {}):
                continue
            # TransformStamped is the pose of the child in the parent: child -> parent points.
            pose = _extrinsics(self._path, parent, child, stamped.transform)
            self._edges.setdefault(child, {})[parent] = pose
            self._edges.setdefault(parent, {})[child] = pose.inverse()

    def _search(self, source: str, target: str) -> Extrinsics | None:
        reached = {source: Extrinsics()}
        frontier = [source]
        while frontier:
            frame = frontier.pop(0)
            if frame == target:
                return reached[frame]
            for neighbour, step in self._edges.get(frame, {}).items():
                if neighbour not in reached:
                    reached[neighbour] = step.compose(reached[frame])
                    frontier.append(neighbour)
        return None


def _extrinsics(path: Path, parent: str, child: str, transform: Any) -> Extrinsics:
    t, q = transform.translation, transform.rotation
    quaternion = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
    translation = np.array([t.x, t.y, t.z], dtype=np.float64)
    norm = float(np.linalg.norm(quaternion))
    if not (np.isfinite(norm) and norm > 1e-6 and np.isfinite(translation).all()):
        raise RecordingError(path, f"tf {parent} -> {child} is not a valid transform")
    return Extrinsics(Rotation.from_quat(quaternion / norm).as_matrix(), translation)


# --- writer -------------------------------------------------------------------------------


class _Layout(NamedTuple):
    """A driver's topic and frame names."""

    color_topic: str
    depth_topic: str
    color_frame: str
    depth_frame: str


LAYOUTS = {
    # The ROS1 realsense_camera driver (R200, ZR300, F200, SR300).
    "realsense_camera": _Layout(
        "/camera/color/image_raw", "/camera/depth/image_raw", "camera_rgb", "camera_depth"
    ),
    # realsense2_camera (ROS1 2.x, ROS2 3.x without the node-name namespace).
    "realsense2_camera": _Layout(
        "/camera/color/image_raw", "/camera/depth/image_rect_raw", "camera_color", "camera_depth"
    ),
}
BASE_FRAME = "camera_link"
#: Pose of an optical frame (x right, y down, z forward) in its body frame (x forward, y left,
#: z up), as every ROS camera driver publishes it.
OPTICAL = Extrinsics(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]))
#: Metres per unit of the 16UC1 depth ROS drivers publish.
ROS_DEPTH_UNITS = 0.001
#: librealsense distortion models as ROS names; models ROS has no name for keep their own.
ROS_DISTORTION = {
    "none": "plumb_bob",
    "brown_conrady": "plumb_bob",
    "kannala_brandt4": "equidistant",
}


def write_ros_bag(path: Path, content: RecordingContent, *, version: int, layout: str) -> None:
    """Write ``content`` as a ROS1 ``.bag`` (``version=1``) or a ROS2 bag folder (``2``, .db3)
    with a driver's ``layout``: raw rgb8 color, 16UC1 millimetre depth, camera_info per
    frame and the camera's tf tree on /tf_static. Atomic."""
    if version not in (1, 2):
        msg = f"ROS version must be 1 or 2, not {version}"
        raise ValueError(msg)
    if layout not in LAYOUTS:
        msg = f"unknown ROS layout {layout!r} (choose from {', '.join(LAYOUTS)})"
        raise ValueError(msg)
    with atomic_path(path) as tmp:
        writer = Writer1(tmp) if version == 1 else Writer2(tmp, version=Writer2.VERSION_LATEST)
        with writer:
            _BagWriter(writer, version, LAYOUTS[layout], content.info).write(content.frames)


class _BagWriter:
    """Serializes one recording's messages for one ROS version."""

    def __init__(self, writer: Any, version: int, layout: _Layout, info: SourceInfo) -> None:
        self.writer = writer
        self.version = version
        self.layout = layout
        self.info = info
        self.typestore = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
        if version == 1:
            # rosbags' Noetic store lacks tf2_msgs; this definition has ROS1's md5 94810edd...
            self.typestore.register(get_types_from_msg(TF_MESSAGE_MSG, TF_MESSAGE))
        self.types = self.typestore.types
        names = [layout.color_topic, layout.depth_topic]
        names += [_camera_info_topic(name) for name in names]
        types = [IMAGE, IMAGE, CAMERA_INFO, CAMERA_INFO]
        self.connections = {
            name: writer.add_connection(name, msgtype, typestore=self.typestore)
            for name, msgtype in zip(names, types, strict=True)
        }
        latched = {"latching": 1} if version == 1 else {}
        self.connections["/tf_static"] = writer.add_connection(
            "/tf_static", TF_MESSAGE, typestore=self.typestore, **latched
        )

    def write(self, frames: Iterable[tuple[StampedImage, StampedImage]]) -> None:
        layout, info = self.layout, self.info
        color_frame = f"{layout.color_frame}_optical_frame"
        depth_frame = f"{layout.depth_frame}_optical_frame"
        for seq, (color, depth) in enumerate(frames):
            if seq == 0:
                self._send("/tf_static", _ns(color.timestamp), self._tf(_ns(color.timestamp)))
            _check_shape(color.image, info.color.intrinsics, "color")
            _check_shape(depth.image, info.depth.intrinsics, "depth")
            metres = depth.image.astype(np.float64) * info.depth_units
            millimetres = quantize_depth(metres, ROS_DEPTH_UNITS)
            for image, encoding, topic, frame, stamp, intrinsics in (
                (
                    color.image,
                    "rgb8",
                    layout.color_topic,
                    color_frame,
                    color.timestamp,
                    info.color.intrinsics,
                ),
                (
                    millimetres,
                    "16UC1",
                    layout.depth_topic,
                    depth_frame,
                    depth.timestamp,
                    info.depth.intrinsics,
                ),
            ):
                ns = _ns(stamp)
                header = self._header(ns, frame, seq)
                self._send(topic, ns, self._image(header, image, encoding))
                self._send(_camera_info_topic(topic), ns, self._camera_info(header, intrinsics))

    def _send(self, topic: str, ns: int, message: Any) -> None:
        msgtype = message.__msgtype__
        if self.version == 1:
            data = self.typestore.serialize_ros1(message, msgtype)
        else:
            data = self.typestore.serialize_cdr(message, msgtype)
        self.writer.write(self.connections[topic], ns, data)

    def _header(self, ns: int, frame_id: str, seq: int) -> Any:
        sec, nanosec = divmod(ns, 1_000_000_000)
        stamp = self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        seq_field = {"seq": seq} if self.version == 1 else {}
        return self.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id, **seq_field)

    def _image(self, header: Any, image: npt.NDArray[Any], encoding: str) -> Any:
        height, width = image.shape[:2]
        data = np.ascontiguousarray(image).view(np.uint8).reshape(-1)
        return self.types[IMAGE](
            header=header,
            height=height,
            width=width,
            encoding=encoding,
            is_bigendian=0,
            step=data.size // height,
            data=data,
        )

    def _camera_info(self, header: Any, intrinsics: Intrinsics) -> Any:
        k = intrinsics.matrix
        p = np.hstack([k, np.zeros((3, 1))])
        coeffs = (
            intrinsics.coeffs[:4] if intrinsics.model == "kannala_brandt4" else intrinsics.coeffs
        )
        matrices = {"d": np.array(coeffs), "k": k.ravel(), "r": np.eye(3).ravel(), "p": p.ravel()}
        if self.version == 1:
            matrices = {name.upper(): value for name, value in matrices.items()}
        roi = self.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        return self.types[CAMERA_INFO](
            header=header,
            height=intrinsics.height,
            width=intrinsics.width,
            distortion_model=ROS_DISTORTION.get(intrinsics.model, intrinsics.model),
            binning_x=0,
            binning_y=0,
            roi=roi,
            **matrices,
        )

    def _tf(self, ns: int) -> Any:
        """camera_link -> {depth, color} body frames -> optical frames, with the link at the
        depth body frame (as the drivers do) and the color placed by the content's extrinsics."""
        layout = self.layout
        depth_to_link = OPTICAL
        color_optical_to_link = depth_to_link.compose(self.info.depth_to_color.inverse())
        color_to_link = color_optical_to_link.compose(OPTICAL.inverse())
        edges = (
            (BASE_FRAME, f"{layout.depth_frame}_frame", Extrinsics()),
            (f"{layout.depth_frame}_frame", f"{layout.depth_frame}_optical_frame", OPTICAL),
            (BASE_FRAME, f"{layout.color_frame}_frame", color_to_link),
            (f"{layout.color_frame}_frame", f"{layout.color_frame}_optical_frame", OPTICAL),
        )
        return self.types[TF_MESSAGE](transforms=[self._transform(ns, *edge) for edge in edges])

    def _transform(self, ns: int, parent: str, child: str, pose: Extrinsics) -> Any:
        types = self.types
        x, y, z = (float(v) for v in pose.translation)
        qx, qy, qz, qw = (float(v) for v in Rotation.from_matrix(pose.rotation).as_quat())
        transform = types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
            rotation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        return types["geometry_msgs/msg/TransformStamped"](
            header=self._header(ns, parent, 0), child_frame_id=child, transform=transform
        )


def _ns(seconds: float) -> int:
    return round(seconds * 1e9)


def _check_shape(image: npt.NDArray[Any], intrinsics: Intrinsics, name: str) -> None:
    if image.shape[:2] != (intrinsics.height, intrinsics.width):
        msg = (
            f"{name} image {_size(image)} does not match its {intrinsics.width}x{intrinsics.height}"
        )
        raise ValueError(msg)
