"""librealsense ROS2 ``.db3`` recordings (SDK 2.55+): reader and writer.

The SDK writes a bare rosbag2 sqlite3 database (tables ``topics`` and ``messages``, no
metadata.yaml), CDR messages, message times in ns since the recording started. What 2.59
writes per stream: ``<prefix>/image/data/compressed`` (PNG, ``rgb8; png compressed bgr8``)
or ``.../compressedDepth`` (12-byte header + 16-bit PNG) -- a raw ``image/data``
(sensor_msgs/Image) is read too; ``<prefix>/image/metadata`` (``key=value;`` text holding
the frame's device ``timestamp`` in ms: the header stamp is only the arrival time since the
recording started); ``<prefix>/info`` (``encoding=Z16;fps=30``); ``<prefix>/camera_info``
(``width=..;fx=..;model=Inverse Brown Conrady;coeffs=..``) and per frame
``<prefix>/image/camera_info`` (sensor_msgs/CameraInfo, model always ``plumb_bob``);
``<prefix>/tf/ref_<g>`` (``rotation=<9 column-major>;translation=<3>``, reference ->
stream) mirrored in ``/tf_static`` (the stream's pose in the reference frame).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from lightest.atomic import atomic_path
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import librealsense_common as rs
from lightest.recordings.codecs import check_size
from lightest.recordings.errors import RecordingError
from lightest.recordings.ros_images import (
    COMPRESSED_DEPTH_HEADER,
    decode_compressed,
    decode_raw,
    intrinsics_from_camera_info,
)
from lightest.recordings.source import StampedImage

if TYPE_CHECKING:
    from collections.abc import Generator
    from contextlib import AbstractContextManager

    from rosbags.typesys.store import Typestore

    from lightest.recordings.source import RecordingContent, SourceInfo, StreamInfo

FORMAT = "librealsense-ros2"
IMAGE_TOPICS = ("image/data/compressed", "image/data/compressedDepth", "image/data")
COMPRESSED, RAW = "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image"
DEPTH_ENCODINGS = ("z16",)
COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8")
WRITE_ENCODINGS = {rs.DEPTH: "Z16", rs.COLOR: "RGB8"}
#: The database layout librealsense 2.59 creates (rosbag2's, without its later tables).
SCHEMA = (
    "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,"
    "serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL)",
    "CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,"
    "timestamp INTEGER NOT NULL, data BLOB NOT NULL)",
    "CREATE INDEX timestamp_idx ON messages (timestamp ASC)",
)
#: Fastest zlib level: the SDK's files are large either way, decoding speed is the same.
PNG_LEVEL = 1
#: Color codecs the writer offers, with their OpenCV encoder parameters.
COLOR_CODECS = {
    "png": [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL],
    "jpeg": [cv2.IMWRITE_JPEG_QUALITY, 92],
}
_CONTAINER_ERRORS = (sqlite3.Error, SerdeError, cv2.error)
_TYPESTORE: Typestore = get_typestore(Stores.ROS2_HUMBLE)
_TYPES = _TYPESTORE.types
#: An image stream's SQL, its parameters and the message type of its rows.
_Query = tuple[str, tuple[int | None, ...], str]


def open_librealsense_ros2(path: Path) -> LibrealsenseRos2Source:
    """Open a librealsense ``.db3`` read-only; raises RecordingError on any bad content."""
    return LibrealsenseRos2Source(path)


def connect_read_only(path: Path) -> sqlite3.Connection:
    """A read-only connection that creates nothing beside the file (no -shm, no -journal).

    ``immutable`` skips locking and journals; only a database left with a ``-wal`` file
    needs the normal read-only mode to see its last transactions.
    """
    uri = path.resolve().as_uri()
    wal = path.with_name(path.name + "-wal").exists()
    # Color and depth are read on their own threads (Recording prefetches each stream);
    # SQLite serializes the shared connection.
    return sqlite3.connect(
        f"{uri}?mode=ro" if wal else f"{uri}?mode=ro&immutable=1",
        uri=True,
        check_same_thread=False,
    )


class LibrealsenseRos2Source:
    """A librealsense ROS2 database as a :class:`~lightest.recordings.source.Source`; a
    corrupt frame raises :class:`RecordingError` naming its stream and index."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._streams = rs.OpenStreams()
        with _reading(path, "corrupt librealsense ROS2 database"):
            self._db = connect_read_only(path)
            try:
                self.info, self._queries = _read_info(path, self._db)
            except BaseException:
                self._db.close()
                raise

    def color_images(self) -> Generator[StampedImage, None, None]:
        return self._streams.track(self._images(self.info.color, depth=False))

    def depth_images(self) -> Generator[StampedImage, None, None]:
        return self._streams.track(self._images(self.info.depth, depth=True))

    def close(self) -> None:
        self._streams.close()
        self._db.close()

    def _images(self, stream: StreamInfo, *, depth: bool) -> Generator[StampedImage, None, None]:
        query, params, msgtype = self._queries[stream.name]

        with _reading(self.path, f"bad {stream.name} frame"):
            for index, (data, metadata) in enumerate(self._db.execute(query, params)):
                with _reading(self.path, f"bad {stream.name} frame {index}"):
                    msg: Any = _TYPESTORE.deserialize_cdr(data, msgtype)
                    if msgtype == COMPRESSED:
                        image = decode_compressed(msg.format, msg.data)
                    else:
                        image = decode_raw(
                            msg.encoding,
                            msg.width,
                            msg.height,
                            msg.step,
                            msg.data,
                            big_endian=bool(msg.is_bigendian),
                        )
                    rs.check_image(image, stream, depth=depth)
                yield StampedImage(_frame_time(msg, metadata), image)


def _reading(path: Path, what: str) -> AbstractContextManager[None]:
    return rs.malformed_is_recording_error(path, what, errors=_CONTAINER_ERRORS)


def _frame_time(msg: Any, metadata: bytes | None) -> float:
    """Seconds: the device timestamp (ms) from the frame's metadata, else the header stamp."""
    if metadata is None:
        return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    return float(fields(_string(metadata))["timestamp"]) / 1000.0


def _string(data: bytes) -> str:
    """The text of a CDR std_msgs/String."""
    msg: Any = _TYPESTORE.deserialize_cdr(data, "std_msgs/msg/String")
    return str(msg.data)


def fields(text: str) -> dict[str, str]:
    """``key=value;key=value`` text as a dict."""
    pairs = (item.split("=", 1) for item in text.split(";") if item.strip())
    return {key.strip(): value.strip() for key, value in pairs}


def _read_info(path: Path, db: sqlite3.Connection) -> tuple[SourceInfo, dict[str, _Query]]:
    topics = {
        name: (topic_id, msgtype)
        for topic_id, name, msgtype in db.execute(
            "SELECT id, name, type FROM topics "
            "WHERE typeof(name) = 'text' AND typeof(type) = 'text'"
        )
    }
    counts = dict(db.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id"))
    with_messages = [name for name, (topic_id, _) in topics.items() if counts.get(topic_id)]
    picked = rs.pick_streams(path, with_messages, IMAGE_TOPICS)
    depth_sensor = picked[rs.DEPTH][0].sensor
    strings = _strings(db, topics, picked, depth_sensor)
    tf_static = _tf_static(db, topics)
    metadata = {
        name: topics.get(f"{stream.prefix}/image/metadata", (None, ""))[0]
        for name, (stream, _) in picked.items()
    }
    # Device timestamps only when every frame of both streams has its metadata.
    use_metadata = all(
        metadata[name] is not None
        and counts.get(metadata[name], 0) == counts.get(topics[topic][0], 0)
        for name, (_, topic) in picked.items()
    )
    facts: dict[str, rs.StreamFacts] = {}
    queries: dict[str, _Query] = {}
    for name, (stream, topic) in picked.items():
        topic_id, msgtype = topics[topic]
        if msgtype not in (COMPRESSED, RAW):
            raise RecordingError(path, f"{topic} has unsupported type {msgtype}")
        facts[name] = rs.StreamFacts(
            stream=stream,
            topic=topic,
            encoding=_encoding(path, stream, strings),
            intrinsics=_intrinsics(path, db, stream, topics, strings),
            count=counts.get(topic_id, 0),
            fps=_fps(strings.get(f"{stream.prefix}/info", "")),
            extrinsics=_extrinsics(stream, topics, strings, tf_static),
        )
        if use_metadata:
            query = (
                "SELECT i.data, (SELECT m.data FROM messages AS m WHERE m.topic_id = ? AND "
                "m.timestamp = i.timestamp ORDER BY m.id LIMIT 1) FROM messages AS i "
                "WHERE i.topic_id = ? ORDER BY i.timestamp, i.id"
            )
            queries[name] = (query, (metadata[name], topic_id), msgtype)
        else:
            query = "SELECT data, NULL FROM messages WHERE topic_id = ? ORDER BY timestamp, id"
            queries[name] = (query, (topic_id,), msgtype)
    units_text = strings.get(f"/device_0/sensor_{depth_sensor}/option/Depth_Units/value")
    depth_units = (
        rs.DEFAULT_DEPTH_UNITS if units_text is None else rs.depth_units_value(float(units_text))
    )
    info = rs.build_info(
        path,
        FORMAT,
        facts[rs.COLOR],
        facts[rs.DEPTH],
        depth_units=depth_units,
        device=fields(strings.get("/device_0/info", "")),
    )
    return info, queries


def _strings(
    db: sqlite3.Connection,
    topics: dict[str, tuple[int, str]],
    picked: dict[str, tuple[rs.StreamId, str]],
    depth_sensor: int,
) -> dict[str, str]:
    """The last std_msgs/String of each static topic the reader needs."""
    wanted = {"/device_0/info", f"/device_0/sensor_{depth_sensor}/option/Depth_Units/value"}
    for stream, _ in picked.values():
        wanted |= {f"{stream.prefix}/info", f"{stream.prefix}/camera_info"}
        wanted |= {name for name in topics if name.startswith(f"{stream.prefix}/tf/ref_")}
    ids = {
        topics[name][0]: name
        for name in wanted
        if name in topics and topics[name][1] == "std_msgs/msg/String"
    }
    if not ids:
        return {}
    marks = ",".join("?" * len(ids))
    strings = {}
    for topic_id, data in db.execute(
        f"SELECT topic_id, data FROM messages WHERE topic_id IN ({marks}) ORDER BY id", list(ids)
    ):
        strings[ids[topic_id]] = _string(data)
    return strings


def _tf_static(db: sqlite3.Connection, topics: dict[str, tuple[int, str]]) -> dict[str, Any]:
    """child frame -> the latest geometry_msgs/TransformStamped of /tf_static."""
    topic_id, msgtype = topics.get("/tf_static", (None, ""))
    if topic_id is None or msgtype != "tf2_msgs/msg/TFMessage":
        return {}
    transforms = {}
    for (data,) in db.execute(
        "SELECT data FROM messages WHERE topic_id = ? ORDER BY id", (topic_id,)
    ):
        message: Any = _TYPESTORE.deserialize_cdr(data, msgtype)
        for transform in message.transforms:
            transforms[transform.child_frame_id] = transform
    return transforms


def _encoding(path: Path, stream: rs.StreamId, strings: dict[str, str]) -> str:
    encoding = fields(strings.get(f"{stream.prefix}/info", "")).get("encoding", "")
    allowed = DEPTH_ENCODINGS if stream.name == rs.DEPTH else COLOR_ENCODINGS
    if encoding.lower() not in allowed:
        raise RecordingError(path, f"unsupported {stream.name} encoding {encoding!r}")
    return encoding.lower()


def _fps(info: str) -> float | None:
    fps = float(fields(info).get("fps", 0))
    return fps if np.isfinite(fps) and fps > 0 else None


def _intrinsics(
    path: Path,
    db: sqlite3.Connection,
    stream: rs.StreamId,
    topics: dict[str, tuple[int, str]],
    strings: dict[str, str],
) -> Intrinsics:
    """From the ``camera_info`` text (it keeps the model), else the first CameraInfo."""
    text = strings.get(f"{stream.prefix}/camera_info")
    if text is not None:
        values = fields(text)
        width, height = int(values["width"]), int(values["height"])
        check_size(width, height)
        k = [float(values[key]) for key in ("fx", "ppx", "fy", "ppy")]
        return rs.as_float32(
            intrinsics_from_camera_info(
                width,
                height,
                [k[0], 0, k[1], 0, k[2], k[3], 0, 0, 1],
                values.get("model", ""),
                [float(c) for c in values.get("coeffs", "").split(",") if c.strip()],
            )
        )
    topic_id, msgtype = topics.get(f"{stream.prefix}/image/camera_info", (None, ""))
    row = None
    if topic_id is not None and msgtype == "sensor_msgs/msg/CameraInfo":
        row = db.execute(
            "SELECT data FROM messages WHERE topic_id = ? ORDER BY id LIMIT 1", (topic_id,)
        ).fetchone()
    if row is None:
        raise RecordingError(path, f"{stream.name} stream has no camera_info")
    info: Any = _TYPESTORE.deserialize_cdr(row[0], msgtype)
    return rs.as_float32(
        intrinsics_from_camera_info(info.width, info.height, info.k, info.distortion_model, info.d)
    )


def _extrinsics(
    stream: rs.StreamId,
    topics: dict[str, tuple[int, str]],
    strings: dict[str, str],
    tf_static: dict[str, Any],
) -> tuple[str, Extrinsics] | None:
    """Reference -> stream from the ``tf/ref_<g>`` text, else from /tf_static."""
    for name in sorted(topics):
        if name.startswith(f"{stream.prefix}/tf/ref_") and name in strings:
            values = fields(strings[name])
            rotation = np.array([float(x) for x in values["rotation"].split(",")])
            translation = np.array([float(x) for x in values["translation"].split(",")])
            if rotation.size != 9 or translation.size != 3:
                msg = f"{name} does not hold a 3x3 rotation and a translation"
                raise ValueError(msg)
            extrinsics = Extrinsics(rotation.reshape(3, 3).T, translation)
            return name.rsplit("/", 1)[1], rs.check_extrinsics(extrinsics)
    transform = tf_static.get(stream.name)
    if transform is None:
        return None
    q, t = transform.transform.rotation, transform.transform.translation
    pose = Extrinsics(rs.rotation_from_quaternion(q.x, q.y, q.z, q.w), np.array([t.x, t.y, t.z]))
    return transform.header.frame_id, rs.check_extrinsics(pose.inverse())


def write_librealsense_ros2(
    path: Path, content: RecordingContent, *, color_codec: str = "png"
) -> None:
    """Write ``content`` as librealsense 2.59 records a D400 (PNG color and depth).

    ``color_codec="jpeg"`` stores color as JPEG (``rgb8; jpeg compressed bgr8``), ten times
    smaller, for recordings that must stay small, such as the embedded default one.
    """
    if color_codec not in COLOR_CODECS:
        msg = f"unknown color codec {color_codec!r} (choose from {', '.join(COLOR_CODECS)})"
        raise ValueError(msg)
    with atomic_path(path) as tmp:
        db = sqlite3.connect(tmp)
        try:
            with db:
                for statement in SCHEMA:
                    db.execute(statement)
                _write(_Db3Writer(db), content, color_codec=color_codec)
        finally:
            db.close()


class _Db3Writer:
    """Appends CDR messages, creating each topic on first use."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self._db = db
        self._topics: dict[str, int] = {}

    def put(self, topic: str, msg: Any, time_ns: int) -> None:
        msgtype = msg.__msgtype__
        if topic not in self._topics:
            cursor = self._db.execute(
                "INSERT INTO topics(name, type, serialization_format, offered_qos_profiles) "
                "VALUES (?, ?, 'cdr', '')",
                (topic, msgtype),
            )
            self._topics[topic] = int(cursor.lastrowid or 0)
        data = _TYPESTORE.serialize_cdr(msg, msgtype)
        self._db.execute(
            "INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)",
            (self._topics[topic], time_ns, bytes(data)),
        )


def _number_list(values: Any) -> str:
    return ",".join(f"{float(v):.9g}" for v in values)


def _write(out: _Db3Writer, content: RecordingContent, *, color_codec: str) -> None:
    """The static messages at time 0, in the SDK's order, then every frame's."""
    info = content.info
    streams = rs.writer_streams()
    out.put("/file_version", _TYPES["std_msgs/msg/UInt32"](data=rs.FILE_VERSION), 0)
    _write_stream_infos(out, streams, info)
    _write_device(out, streams, info)
    _write_transforms(out, streams, info)
    origin = None
    for number, (color, depth) in enumerate(content.frames, start=1):
        rs.check_frame(color.image, depth.image, info)
        origin = min(color.timestamp, depth.timestamp) if origin is None else origin
        for name, frame in ((rs.DEPTH, depth), (rs.COLOR, color)):
            time_ns = rs.message_time_ns(frame.timestamp, origin)
            _write_image(out, streams[name], frame, number, time_ns, info, color_codec=color_codec)


def _write_stream_infos(out: _Db3Writer, streams: dict[str, rs.StreamId], info: SourceInfo) -> None:
    """Each stream's encoding, frame rate and calibration, as ``key=value`` text."""
    string = _TYPES["std_msgs/msg/String"]
    for name, stream in streams.items():
        stream_info = info.depth if name == rs.DEPTH else info.color
        fps = round(stream_info.fps or 30)
        out.put(f"{stream.prefix}/info", string(f"encoding={WRITE_ENCODINGS[name]};fps={fps}"), 0)
        intr = stream_info.intrinsics
        out.put(
            f"{stream.prefix}/camera_info",
            string(
                f"width={intr.width};height={intr.height};fx={intr.fx:.9g};ppx={intr.cx:.9g};"
                f"fy={intr.fy:.9g};ppy={intr.cy:.9g};model={rs.model_name(intr.model)};"
                f"coeffs={_number_list(intr.coeffs)}"
            ),
            0,
        )


def _write_device(out: _Db3Writer, streams: dict[str, rs.StreamId], info: SourceInfo) -> None:
    """The device's info, then each sensor's name and options."""
    string = _TYPES["std_msgs/msg/String"]
    device = {
        "Name": "lightest synthetic camera",
        **{str(k): str(v) for k, v in info.device.items()},
    }
    out.put("/device_0/info", string(";".join(f"{k}={v}" for k, v in device.items())), 0)
    for name, stream in streams.items():
        sensor = f"/device_0/sensor_{stream.sensor}"
        out.put(
            f"{sensor}/info",
            string(f"Name={rs.DEPTH_SENSOR if name == rs.DEPTH else rs.COLOR_SENSOR}"),
            0,
        )
        for option, value, description in rs.sensor_options(stream, depth_units=info.depth_units):
            out.put(f"{sensor}/option/{option}/value", string(f"{value:.9g}"), 0)
            out.put(f"{sensor}/option/{option}/description", string(description), 0)


def _write_transforms(out: _Db3Writer, streams: dict[str, rs.StreamId], info: SourceInfo) -> None:
    """Each stream's extrinsics twice: as the SDK's ``tf/ref_<g>`` text and on /tf_static."""
    types = _TYPES
    string = types["std_msgs/msg/String"]
    transforms = []
    reference = f"ref_{rs.REFERENCE_GROUP}"
    for name, stream in streams.items():
        extrinsics = rs.reference_to_stream(stream, depth_to_color=info.depth_to_color)
        out.put(
            f"{stream.prefix}/tf/{reference}",
            string(
                f"rotation={_number_list(extrinsics.rotation.T.ravel())};"
                f"translation={_number_list(extrinsics.translation)}"
            ),
            0,
        )
        pose = extrinsics.inverse()
        x, y, z, w = rs.quaternion_from_rotation(pose.rotation)
        transforms.append(
            types["geometry_msgs/msg/TransformStamped"](
                header=types["std_msgs/msg/Header"](
                    stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                    frame_id=reference,
                ),
                child_frame_id=name,
                transform=types["geometry_msgs/msg/Transform"](
                    translation=types["geometry_msgs/msg/Vector3"](*pose.translation.tolist()),
                    rotation=types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
                ),
            )
        )
    out.put("/tf_static", types["tf2_msgs/msg/TFMessage"](transforms=transforms), 0)


def _write_image(
    out: _Db3Writer,
    stream: rs.StreamId,
    frame: StampedImage,
    number: int,
    time_ns: int,
    info: SourceInfo,
    *,
    color_codec: str,
) -> None:
    """One stream's image of frame ``number``, its metadata and its calibration."""
    name = stream.name
    header = _TYPES["std_msgs/msg/Header"](
        stamp=_TYPES["builtin_interfaces/msg/Time"](sec=time_ns // 10**9, nanosec=time_ns % 10**9),
        frame_id=name,
    )
    if name == rs.DEPTH:
        topic, fmt = "image/data/compressedDepth", "16UC1; compressedDepth png"
        # A zero ConfigHeader, as librealsense writes it: no depth quantization.
        data = bytes(COMPRESSED_DEPTH_HEADER) + _encode(frame.image, "png")
        extra = f"depth_units={info.depth_units:.9g};"
    else:
        topic, fmt = "image/data/compressed", f"rgb8; {color_codec} compressed bgr8"
        data = _encode(np.ascontiguousarray(frame.image[..., ::-1]), color_codec)
        extra = ""
    out.put(
        f"{stream.prefix}/{topic}",
        _TYPES[COMPRESSED](header=header, format=fmt, data=np.frombuffer(data, dtype=np.uint8)),
        time_ns,
    )
    out.put(
        f"{stream.prefix}/image/metadata",
        _TYPES["std_msgs/msg/String"](
            f"Frame number={number};timestamp_domain=System Time;"
            f"system_time={frame.timestamp * 1000:.6f};"
            f"timestamp={frame.timestamp * 1000:.6f};{extra}"
        ),
        time_ns,
    )
    intr = (info.depth if name == rs.DEPTH else info.color).intrinsics
    out.put(f"{stream.prefix}/image/camera_info", _camera_info(header, intr), time_ns)


def _camera_info(header: Any, intr: Intrinsics) -> Any:
    """The calibration message each image is followed by."""
    types = _TYPES
    return types["sensor_msgs/msg/CameraInfo"](
        header=header,
        height=intr.height,
        width=intr.width,
        distortion_model="plumb_bob",
        d=np.array(intr.coeffs, dtype=np.float64),
        k=intr.matrix.ravel(),
        r=np.eye(3).ravel(),
        p=np.hstack([intr.matrix, np.zeros((3, 1))]).ravel(),
        binning_x=0,
        binning_y=0,
        roi=types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def _encode(image: np.ndarray, codec: str) -> bytes:
    ok, data = cv2.imencode(f".{codec}", image, COLOR_CODECS[codec])
    if not ok:
        msg = f"{codec} encoding of a {image.shape} {image.dtype} image failed"
        raise ValueError(msg)
    return data.tobytes()
