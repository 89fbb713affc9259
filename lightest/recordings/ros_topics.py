"""The image topics of a generic ROS bag: which hold color and which depth, and their
camera_info calibration."""

from __future__ import annotations

from contextlib import closing
from dataclasses import dataclass, replace
from itertools import islice
from typing import TYPE_CHECKING, Any

from lightest.recordings.codecs import ImageDecodeError
from lightest.recordings.errors import RecordingError
from lightest.recordings.ros_images import intrinsics_from_camera_info

if TYPE_CHECKING:
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import Connection

    from lightest.interfaces import Intrinsics

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


#: Raw depth encodings (REP 118: 16-bit millimetres, float metres) and their metres per unit.
DEPTH_UNITS = {"16uc1": 0.001, "mono16": 0.001, "z16": 0.001, "32fc1": 1.0}
COLOR_ENCODINGS = frozenset({"rgb8", "bgr8", "rgba8", "bgra8", "8uc3", "rgb", "bgr"})
#: Depth topics already in the color camera (realsense2_camera, openni).
REGISTERED_MARKERS = ("aligned_depth_to_color", "depth_registered")
#: image_transport sub-topics: ``.../image_raw/compressed`` belongs to ``.../image_raw``.
TRANSPORTS = frozenset({"compressed", "compressedDepth", "theora"})


@dataclass(frozen=True)
class Topic:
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


def topic_connections(reader: AnyReader, topic: str) -> list[Connection]:
    return [c for c in reader.connections if c.topic == topic]


def first_messages(reader: AnyReader, topic: str, count: int) -> list[tuple[int, Any]]:
    """The first ``count`` (bag time ns, message) pairs of a topic."""
    connections = topic_connections(reader, topic)
    with closing(reader.messages(connections=connections)) as messages:
        return [
            (bag_ns, reader.deserialize(raw, connection.msgtype))
            for connection, bag_ns, raw in islice(messages, count)
        ]


def frame_name(frame_id: str) -> str:
    """tf2 frame names have no leading slash; ROS1 tf allowed one."""
    return frame_id.strip().lstrip("/")


def image_topics(reader: AnyReader) -> list[Topic]:
    topics = []
    for name, info in reader.topics.items():
        if info.msgtype not in (IMAGE, COMPRESSED_IMAGE) or not info.msgcount:
            continue
        first = first_messages(reader, name, 1)
        if not first:
            continue
        message = first[0][1]
        compressed = info.msgtype == COMPRESSED_IMAGE
        topics.append(
            Topic(
                name=name,
                compressed=compressed,
                encoding=message.format if compressed else message.encoding,
                frame_id=frame_name(message.header.frame_id),
                count=info.msgcount,
            )
        )
    return topics


def choose_topic(path: Path, topics: list[Topic], wanted: str | None, kind: str) -> Topic:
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
    return min(candidates, key=Topic.rank)


def camera_info_topic(image_topic: str) -> str:
    """``/camera/color/image_raw[/compressed]`` -> ``/camera/color/camera_info``."""
    base, last = image_topic.rsplit("/", 1)
    if last in TRANSPORTS:
        base = base.rsplit("/", 1)[0]
    return f"{base}/camera_info"


def read_camera_info(path: Path, reader: AnyReader, image_topic: str) -> Intrinsics | None:
    name = camera_info_topic(image_topic)
    info = reader.topics.get(name)
    if info is None or info.msgtype != CAMERA_INFO:
        return None
    first = first_messages(reader, name, 1)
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
