"""librealsense ROS1 ``.bag`` recordings (SDK 2.x up to 2.54): reader and writer.

Per stream the SDK writes ``<prefix>/image/data`` (sensor_msgs/Image, header stamp = the
frame's device timestamp), ``<prefix>/image/metadata`` (diagnostic_msgs/KeyValue),
``<prefix>/info`` (its own realsense_msgs/StreamInfo: fps, encoding),
``<prefix>/info/camera_info`` (sensor_msgs/CameraInfo with librealsense's model name) and
``<prefix>/tf/<group>`` (geometry_msgs/Transform, reference -> stream), plus the
``Depth_Units`` option (std_msgs/Float32) per sensor and the device info (KeyValue).
The SDK's image messages carry 4 bytes after the pixel data, so images are parsed here
(which is also the fast path: the pixels stay a view of the message bytes).
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, Any

import numpy as np
from rosbags.rosbag1 import Reader, ReaderError, Writer, WriterError
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.msg import TypesysError

from lightest.atomic import atomic_path
from lightest.interfaces import Extrinsics
from lightest.recordings import librealsense_common as rs
from lightest.recordings.codecs import ImageDecodeError
from lightest.recordings.errors import RecordingError
from lightest.recordings.ros_images import decode_raw, intrinsics_from_camera_info
from lightest.recordings.source import StampedImage

if TYPE_CHECKING:
    from collections.abc import Callable, Generator
    from contextlib import AbstractContextManager
    from pathlib import Path

    from rosbags.interfaces import Connection

    from lightest.interfaces import Intrinsics
    from lightest.recordings.source import RecordingContent, SourceInfo, StreamInfo

FORMAT = "librealsense-ros1"
STREAM_INFO = "realsense_msgs/msg/StreamInfo"
#: librealsense's own message definition (its md5 must match what the SDK compiled in).
STREAM_INFO_DEFINITION = "uint32 fps\nstring encoding\nbool is_recommended\n"
DEPTH_ENCODINGS = ("mono16", "16uc1", "z16")
COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8")
#: Encodings our writer states, as the SDK names z16 and rgb8 streams.
WRITE_ENCODINGS = {rs.DEPTH: "mono16", rs.COLOR: "rgb8"}
#: What librealsense puts after the pixels of a sensor_msgs/Image.
IMAGE_TRAILER = bytes(4)
#: Bag time of the messages recorded before the first frame.
STATIC_NS = 1
_CONTAINER_ERRORS = (ReaderError, SerdeError, TypesysError)
_NOETIC = get_typestore(Stores.ROS1_NOETIC)


def open_librealsense_ros1(path: Path) -> LibrealsenseRos1Source:
    """Open a librealsense ``.bag`` read-only; raises RecordingError on any bad content."""
    return LibrealsenseRos1Source(path)


class LibrealsenseRos1Source:
    """A librealsense ROS1 bag as a :class:`~lightest.recordings.source.Source`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._streams = rs.OpenStreams()
        with _reading(path, "corrupt librealsense ROS1 bag"), Reader(path) as reader:
            self.info: SourceInfo = _read_info(path, reader)

    def color_images(self) -> Generator[StampedImage, None, None]:
        return self._streams.track(self._images(self.info.color, depth=False))

    def depth_images(self) -> Generator[StampedImage, None, None]:
        return self._streams.track(self._images(self.info.depth, depth=True))

    def close(self) -> None:
        self._streams.close()

    def _images(self, stream: StreamInfo, *, depth: bool) -> Generator[StampedImage, None, None]:
        # One reader per stream: each keeps its own decompressed chunk.
        with _reading(self.path, f"bad {stream.name} frame"), Reader(self.path) as reader:
            connections = [c for c in reader.connections if c.topic == stream.topic]
            for _, _, raw in reader.messages(connections=connections):
                timestamp, image = decode_image(raw)
                rs.check_image(image, stream, depth=depth)
                yield StampedImage(timestamp, image)


def _reading(path: Path, what: str) -> AbstractContextManager[None]:
    return rs.malformed_is_recording_error(path, what, errors=_CONTAINER_ERRORS)


def decode_image(raw: bytes | memoryview) -> tuple[float, np.ndarray]:
    """``(header stamp s, pixels)`` of a serialized sensor_msgs/Image, pixels as a view."""
    view = memoryview(raw)
    sec, nsec, frame_id = struct.unpack_from("<4xIII", view, 0)
    offset = 16 + frame_id
    height, width, encoding_length = struct.unpack_from("<III", view, offset)
    offset += 12
    encoding = bytes(view[offset : offset + encoding_length]).decode("ascii")
    offset += encoding_length
    big_endian, step, size = struct.unpack_from("<BII", view, offset)
    offset += 9
    if offset + size > len(view):
        msg = f"image message of {len(view)} bytes announces {size} bytes of pixels"
        raise ImageDecodeError(msg)
    data = np.frombuffer(view, dtype=np.uint8, count=size, offset=offset)
    image = decode_raw(encoding, width, height, step, data, big_endian=bool(big_endian))
    return sec + nsec * 1e-9, image


def _deserializer(connections: list[Connection]) -> Callable[[bytes, str], Any]:
    """Deserialization with the Noetic types (compiled once per process) plus the custom
    ones (realsense_msgs) from the bag's own definitions, in a store of this file's own."""
    custom: dict[str, Any] = {}
    for connection in connections:
        if connection.msgtype not in _NOETIC.fielddefs and connection.msgtype not in custom:
            custom.update(get_types_from_msg(connection.msgdef.data, connection.msgtype))
    if not custom:
        return _NOETIC.deserialize_ros1
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(custom)

    def deserialize(raw: bytes, msgtype: str) -> Any:
        return (store if msgtype in custom else _NOETIC).deserialize_ros1(raw, msgtype)

    return deserialize


def _read_info(path: Path, reader: Reader) -> SourceInfo:
    topics = {c.topic for c in reader.connections if c.msgcount}
    streams = {
        name: stream for name, (stream, _) in rs.pick_streams(path, topics, ("image/data",)).items()
    }
    wanted = {
        "/device_0/info",
        f"/device_0/sensor_{streams[rs.DEPTH].sensor}/option/Depth_Units/value",
    }
    for stream in streams.values():
        wanted |= {f"{stream.prefix}/info", f"{stream.prefix}/info/camera_info"}
    tf_prefixes = tuple(f"{stream.prefix}/tf/" for stream in streams.values())
    static = [c for c in reader.connections if c.topic in wanted or c.topic.startswith(tf_prefixes)]
    deserialize = _deserializer(static)
    messages: dict[str, list[Any]] = {}
    for connection, _, raw in reader.messages(connections=static):
        msg = deserialize(raw, connection.msgtype)
        messages.setdefault(connection.topic, []).append(msg)
    facts = {}
    for name, stream in streams.items():
        prefix = stream.prefix
        counts = [c.msgcount for c in reader.connections if c.topic == f"{prefix}/image/data"]
        facts[name] = _stream_facts(path, stream, messages, count=sum(counts))
    depth_units = rs.DEFAULT_DEPTH_UNITS
    for topic, values in messages.items():
        if rs.option_of(topic) is not None:
            depth_units = rs.depth_units_value(values[-1].data)
    device = {kv.key: kv.value for kv in messages.get("/device_0/info", [])}
    return rs.build_info(
        path, FORMAT, facts[rs.COLOR], facts[rs.DEPTH], depth_units=depth_units, device=device
    )


def _stream_facts(
    path: Path, stream: rs.StreamId, messages: dict[str, list[Any]], *, count: int
) -> rs.StreamFacts:
    prefix = stream.prefix
    infos = messages.get(f"{prefix}/info", [])
    cameras = messages.get(f"{prefix}/info/camera_info", [])
    if not infos or not cameras:
        raise RecordingError(path, f"{stream.name} stream has no stream info or camera_info")
    encoding = infos[0].encoding.strip().lower()
    allowed = DEPTH_ENCODINGS if stream.name == rs.DEPTH else COLOR_ENCODINGS
    if encoding not in allowed:
        raise RecordingError(path, f"unsupported {stream.name} encoding {infos[0].encoding!r}")
    camera = cameras[0]
    intrinsics = intrinsics_from_camera_info(
        camera.width, camera.height, camera.K, camera.distortion_model, camera.D
    )
    extrinsics = None
    for topic, transforms in sorted(messages.items()):
        if topic.startswith(f"{prefix}/tf/"):
            transform = transforms[0]
            q, t = transform.rotation, transform.translation
            reference_to_stream = Extrinsics(
                rs.rotation_from_quaternion(q.x, q.y, q.z, q.w), np.array([t.x, t.y, t.z])
            )
            extrinsics = (topic.rsplit("/", 1)[1], rs.check_extrinsics(reference_to_stream))
            break
    return rs.StreamFacts(
        stream=stream,
        topic=f"{prefix}/image/data",
        encoding=encoding,
        intrinsics=rs.as_float32(intrinsics),
        count=count,
        fps=float(infos[0].fps) or None,
        extrinsics=extrinsics,
    )


def write_librealsense_ros1(path: Path, content: RecordingContent) -> None:
    """Write ``content`` as librealsense 2.54 records a D400 (raw rgb8 color, z16 depth)."""
    try:
        with atomic_path(path) as tmp, Writer(tmp) as writer:
            _write(writer, content)
    except WriterError as err:
        msg = f"cannot write {path}: {err}"
        raise OSError(msg) from err


def _write(writer: Writer, content: RecordingContent) -> None:
    """The device's and each stream's static messages, then every frame's."""
    out, info = _Ros1Writer(writer), content.info
    streams = rs.writer_streams()
    _write_device(out, info)
    for name, stream in streams.items():
        _write_stream(out, name, stream, info)
    origin = None
    for number, (color, depth) in enumerate(content.frames, start=1):
        rs.check_frame(color.image, depth.image, info)
        origin = min(color.timestamp, depth.timestamp) if origin is None else origin
        for name, frame in ((rs.DEPTH, depth), (rs.COLOR, color)):
            _write_image(out, name, streams[name], frame, number, origin)


class _Ros1Writer:
    """Serializes ROS1 messages, librealsense's StreamInfo among them, creating each topic's
    connection on first use."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.typestore = get_typestore(Stores.ROS1_NOETIC)
        self.typestore.register(get_types_from_msg(STREAM_INFO_DEFINITION, STREAM_INFO))
        self.types = self.typestore.types
        self.connections: dict[str, Connection] = {}

    def put(self, topic: str, msg: Any, time_ns: int) -> None:
        msgtype = msg.__msgtype__
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.typestore
            )
        data = bytes(self.typestore.serialize_ros1(msg, msgtype))
        if msgtype == "sensor_msgs/msg/Image":
            # The SDK reads (and writes) 4 bytes past the pixels: without them it overruns.
            data += IMAGE_TRAILER
        self.writer.write(self.connections[topic], time_ns, data)

    def key_value(self, key: str, value: str) -> Any:
        return self.types["diagnostic_msgs/msg/KeyValue"](key=key, value=value)

    def header(self, seq: int, sec: int, nanosec: int, frame_id: str) -> Any:
        stamp = self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        return self.types["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame_id)


def _write_device(out: _Ros1Writer, info: SourceInfo) -> None:
    """The file version and the device's info."""
    out.put("/file_version", out.types["std_msgs/msg/UInt32"](data=rs.FILE_VERSION), STATIC_NS)
    device = {
        "Name": "lightest synthetic camera",
        **{str(k): str(v) for k, v in info.device.items()},
    }
    for key, value in device.items():
        out.put("/device_0/info", out.key_value(key, value), STATIC_NS)


def _write_stream(out: _Ros1Writer, name: str, stream: rs.StreamId, info: SourceInfo) -> None:
    """A stream's sensor name, stream info, calibration, extrinsics and sensor options."""
    types = out.types
    stream_info = info.depth if name == rs.DEPTH else info.color
    sensor = f"/device_0/sensor_{stream.sensor}"
    sensor_name = rs.DEPTH_SENSOR if name == rs.DEPTH else rs.COLOR_SENSOR
    out.put(f"{sensor}/info", out.key_value("Name", sensor_name), STATIC_NS)
    fps = round(stream_info.fps or 30)
    out.put(
        f"{stream.prefix}/info",
        types[STREAM_INFO](fps=fps, encoding=WRITE_ENCODINGS[name], is_recommended=False),
        STATIC_NS,
    )
    out.put(
        f"{stream.prefix}/info/camera_info",
        _camera_info(out, stream_info.intrinsics),
        STATIC_NS,
    )
    extrinsics = rs.reference_to_stream(stream, depth_to_color=info.depth_to_color)
    x, y, z, w = rs.quaternion_from_rotation(extrinsics.rotation)
    out.put(
        f"{stream.prefix}/tf/{rs.REFERENCE_GROUP}",
        types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](*extrinsics.translation.tolist()),
            rotation=types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        ),
        STATIC_NS,
    )
    float32_type, string_type = types["std_msgs/msg/Float32"], types["std_msgs/msg/String"]
    for option, number, description in rs.sensor_options(stream, depth_units=info.depth_units):
        out.put(f"{sensor}/option/{option}/value", float32_type(data=number), STATIC_NS)
        out.put(f"{sensor}/option/{option}/description", string_type(data=description), STATIC_NS)


def _camera_info(out: _Ros1Writer, intr: Intrinsics) -> Any:
    types = out.types
    return types["sensor_msgs/msg/CameraInfo"](
        header=out.header(0, 0, 0, ""),
        height=intr.height,
        width=intr.width,
        distortion_model=rs.model_name(intr.model),
        D=np.array(intr.coeffs, dtype=np.float64),
        K=np.array(intr.matrix.ravel(), dtype=np.float64),
        R=np.zeros(9),
        P=np.zeros(12),
        binning_x=0,
        binning_y=0,
        roi=types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def _write_image(
    out: _Ros1Writer,
    name: str,
    stream: rs.StreamId,
    frame: StampedImage,
    number: int,
    origin: float,
) -> None:
    """One stream's image of frame ``number`` and its metadata, at its time since ``origin``."""
    pixels = np.ascontiguousarray(frame.image)
    if name == rs.DEPTH:
        pixels = pixels.astype("<u2", copy=False)
    sec = int(np.floor(frame.timestamp))
    nanosec = min(round((frame.timestamp - sec) * 1e9), 999_999_999)
    header = out.header(number, sec, nanosec, str(rs.REFERENCE_GROUP))
    time_ns = rs.message_time_ns(frame.timestamp, origin)
    height, width = pixels.shape[:2]
    out.put(
        f"{stream.prefix}/image/data",
        out.types["sensor_msgs/msg/Image"](
            header=header,
            height=height,
            width=width,
            encoding=WRITE_ENCODINGS[name],
            is_bigendian=0,
            step=pixels.strides[0],
            data=pixels.reshape(-1).view(np.uint8),
        ),
        time_ns,
    )
    for key, value in (
        ("system_time", f"{frame.timestamp * 1000:.6f}"),
        ("timestamp_domain", "System Time"),
    ):
        out.put(f"{stream.prefix}/image/metadata", out.key_value(key, value), time_ns)
