"""Generic ROS1/ROS2 RGB-D bags: layouts, topic choice, tf chaining, decoding, bad input."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import (
    DepthRegistration,
    RecordingContent,
    RecordingError,
    SourceInfo,
    StampedImage,
    StreamInfo,
    open_recording,
    write_recording,
)
from lightest.recordings.detect import detect_format

if TYPE_CHECKING:
    from pathlib import Path

COLOR = Intrinsics(64, 48, 60.0, 61.0, 31.5, 23.75)
DEPTH = Intrinsics(40, 30, 44.0, 44.5, 19.5, 14.5, "brown_conrady", (0.1, -0.05, 0.001, 0.002, 0.0))
DEPTH_TO_COLOR = Extrinsics(
    Rotation.from_euler("xyz", [0.02, -0.03, 0.01]).as_matrix(), [0.058, -0.001, 0.002]
)
#: Header stamps in whole nanoseconds: exactly representable round trips.
STAMPS_NS = [1_700_000_000_000_000_000 + i * 33_333_333 for i in range(4)]


def _frames(rng: np.random.Generator, n: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    return [
        (
            rng.integers(0, 256, (COLOR.height, COLOR.width, 3), dtype=np.uint8),
            rng.integers(0, 9000, (DEPTH.height, DEPTH.width), dtype=np.uint16),
        )
        for _ in range(n)
    ]


def _content(frames: list[tuple[np.ndarray, np.ndarray]]) -> RecordingContent:
    info = SourceInfo(
        format="synth",
        color=StreamInfo("color", "rgb8", COLOR, len(frames), 30.0),
        depth=StreamInfo("depth", "z16", DEPTH, len(frames), 30.0),
        depth_to_color=DEPTH_TO_COLOR,
        depth_units=0.001,
    )
    pairs = (
        (StampedImage(ns / 1e9, color), StampedImage(ns / 1e9, depth))
        for ns, (color, depth) in zip(STAMPS_NS, frames, strict=False)
    )
    return RecordingContent(info, pairs)


class Bag:
    """A hand-built bag, independent of the writer under test."""

    def __init__(self, path: Path, version: int, *, storage: StoragePlugin = StoragePlugin.SQLITE3):
        self.version = version
        if version == 1:
            self.store = get_typestore(Stores.ROS1_NOETIC)
            self.store.register(
                get_types_from_msg(
                    "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
                )
            )
            self.writer: Any = Writer1(path)
        else:
            self.store = get_typestore(Stores.ROS2_HUMBLE)
            self.writer = Writer2(path, version=9, storage_plugin=storage)
        self.types = self.store.types
        self.connections: dict[str, Any] = {}

    def __enter__(self) -> Bag:
        self.writer.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.writer.close()

    def add(self, topic: str, ns: int, message: Any) -> None:
        msgtype = message.__msgtype__
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.store
            )
        if self.version == 1:
            data = self.store.serialize_ros1(message, msgtype)
        else:
            data = self.store.serialize_cdr(message, msgtype)
        self.writer.write(self.connections[topic], ns, data)

    def header(self, ns: int, frame: str) -> Any:
        stamp = self.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        seq = {"seq": 0} if self.version == 1 else {}
        return self.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **seq)

    def image(
        self,
        topic: str,
        ns: int,
        frame: str,
        image: np.ndarray,
        encoding: str,
        *,
        stamp_ns: int | None = None,
    ) -> None:
        """``stamp_ns``: the header stamp when it differs from the bag time ``ns``."""
        data = np.ascontiguousarray(image).view(np.uint8).reshape(-1)
        message = self.types["sensor_msgs/msg/Image"](
            header=self.header(ns if stamp_ns is None else stamp_ns, frame),
            height=image.shape[0],
            width=image.shape[1],
            encoding=encoding,
            is_bigendian=0,
            step=data.size // image.shape[0],
            data=data,
        )
        self.add(topic, ns, message)

    def compressed(self, topic: str, ns: int, frame: str, fmt: str, data: bytes) -> None:
        message = self.types["sensor_msgs/msg/CompressedImage"](
            header=self.header(ns, frame), format=fmt, data=np.frombuffer(data, dtype=np.uint8)
        )
        self.add(topic, ns, message)

    def camera_info(self, topic: str, ns: int, frame: str, intrinsics: Intrinsics) -> None:
        k = intrinsics.matrix.ravel()
        matrices = {"d": np.array(intrinsics.coeffs), "k": k, "r": np.eye(3).ravel()}
        matrices["p"] = np.hstack([intrinsics.matrix, np.zeros((3, 1))]).ravel()
        if self.version == 1:
            matrices = {key.upper(): value for key, value in matrices.items()}
        roi = self.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        model = "plumb_bob" if intrinsics.model in ("none", "brown_conrady") else intrinsics.model
        message = self.types["sensor_msgs/msg/CameraInfo"](
            header=self.header(ns, frame),
            height=intrinsics.height,
            width=intrinsics.width,
            distortion_model=model,
            binning_x=0,
            binning_y=0,
            roi=roi,
            **matrices,
        )
        self.add(topic, ns, message)

    def tf(self, topic: str, ns: int, edges: list[tuple[str, str, np.ndarray]]) -> None:
        """``edges``: (parent, child, 4x4 pose of child in parent)."""
        types = self.types
        transforms = []
        for parent, child, pose in edges:
            x, y, z = pose[:3, 3]
            qx, qy, qz, qw = Rotation.from_matrix(pose[:3, :3]).as_quat()
            transform = types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                rotation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
            )
            transforms.append(
                types["geometry_msgs/msg/TransformStamped"](
                    header=self.header(ns, parent), child_frame_id=child, transform=transform
                )
            )
        self.add(topic, ns, types["tf2_msgs/msg/TFMessage"](transforms=transforms))


def _pose(rotvec: list[float], translation: list[float]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    pose[:3, 3] = translation
    return pose


def _read_all(path: Path, **options: Any) -> tuple[Any, list[StampedImage], list[StampedImage]]:
    with open_recording(path, **options) as recording:
        colors = list(recording.source.color_images())
        depths = list(recording.source.depth_images())
        return recording.info, colors, depths


# --- writer round trips ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fmt", "name", "depth_topic"),
    [
        ("ros1", "recording_ros1.bag", "/camera/depth/image_raw"),
        ("ros2", "recording_ros2", "/camera/depth/image_rect_raw"),
    ],
)
def test_written_bag_round_trips(tmp_path: Path, fmt: str, name: str, depth_topic: str) -> None:
    frames = _frames(np.random.default_rng(1))
    path = tmp_path / name
    write_recording(path, _content(frames), fmt=fmt)
    assert detect_format(path) == fmt
    with open_recording(path) as recording:
        info = recording.info
        assert info.format == fmt
        assert (info.color.topic, info.depth.topic) == ("/camera/color/image_raw", depth_topic)
        assert info.color.intrinsics == COLOR
        assert info.depth.intrinsics == DEPTH
        assert info.depth_units == 0.001
        assert not info.depth_registered
        np.testing.assert_allclose(
            info.depth_to_color.rotation, DEPTH_TO_COLOR.rotation, atol=1e-12
        )
        np.testing.assert_allclose(
            info.depth_to_color.translation, DEPTH_TO_COLOR.translation, atol=1e-12
        )
        assert (len(recording), info.depth.count, recording.fps) == (4, 4, 30.0)
        colors = list(recording.source.color_images())
        depths = list(recording.source.depth_images())
        assert [c.timestamp for c in colors] == [ns / 1e9 for ns in STAMPS_NS]
        assert [d.timestamp for d in depths] == [ns / 1e9 for ns in STAMPS_NS]
        for (color, depth), got_color, got_depth in zip(frames, colors, depths, strict=True):
            np.testing.assert_array_equal(got_color.image, color)
            np.testing.assert_array_equal(got_depth.image, depth)
        registration = DepthRegistration(DEPTH, COLOR, info.depth_to_color, depth_units=0.001)
        rgbd = list(recording.frames())
        assert [f.index for f in rgbd] == [0, 1, 2, 3]
        for (_, depth), frame in zip(frames, rgbd, strict=True):
            np.testing.assert_array_equal(frame.depth, registration(depth))


def test_writer_replaces_existing_bag_atomically(tmp_path: Path) -> None:
    path = tmp_path / "recording_ros2"
    frames = _frames(np.random.default_rng(2))
    write_recording(path, _content(frames[:2]), fmt="ros2")
    write_recording(path, _content(frames), fmt="ros2")
    assert len(open_recording(path)) == 4
    bad = [(frames[0][0][:10], frames[0][1])]
    with pytest.raises(ValueError, match="color image"):
        write_recording(path, _content(bad), fmt="ros2")
    assert len(open_recording(path)) == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recording_ros2"]


# --- driver layouts -------------------------------------------------------------------------


def _realsense2_bag(path: Path, version: int, frames: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """realsense2_camera: color, depth, aligned depth (in the color camera), compressed
    transports and infrared, with the camera's tf tree."""
    aligned = DepthRegistration(DEPTH, COLOR, DEPTH_TO_COLOR, depth_units=0.001)
    optical = _pose([-np.pi / 2, 0, -np.pi / 2], [0, 0, 0])
    color_body = _pose([0.01, 0.02, 0.0], [0.0, 0.015, 0.0])
    c_frame, d_frame = "camera_color_optical_frame", "camera_depth_optical_frame"
    with Bag(path, version) as bag:
        bag.tf(
            "/tf_static",
            STAMPS_NS[0],
            [
                ("camera_link", "camera_depth_frame", np.eye(4)),
                ("camera_depth_frame", d_frame, optical),
                ("camera_link", "camera_color_frame", color_body),
                ("camera_color_frame", c_frame, optical),
            ],
        )
        for ns, (color, depth) in zip(STAMPS_NS, frames, strict=False):
            mm = np.nan_to_num(aligned(depth) * 1000).astype(np.uint16)
            jpeg = cv2.imencode(".jpg", color[..., ::-1])[1].tobytes()
            fmt = "rgb8; jpeg compressed bgr8"
            bag.image("/camera/color/image_raw", ns, c_frame, color, "rgb8")
            bag.compressed("/camera/color/image_raw/compressed", ns, c_frame, fmt, jpeg)
            bag.image("/camera/depth/image_rect_raw", ns, d_frame, depth, "16UC1")
            depth_png = bytes(12) + cv2.imencode(".png", depth)[1].tobytes()
            compressed_depth = "/camera/depth/image_rect_raw/compressedDepth"
            bag.compressed(compressed_depth, ns, d_frame, "16UC1; compressedDepth", depth_png)
            bag.image("/camera/aligned_depth_to_color/image_raw", ns, c_frame, mm, "16UC1")
            infrared = (depth % 256).astype(np.uint8)
            bag.image(
                "/camera/infra1/image_rect_raw",
                ns,
                "camera_infra1_optical_frame",
                infrared,
                "mono8",
            )
            bag.camera_info("/camera/color/camera_info", ns, c_frame, COLOR)
            bag.camera_info("/camera/depth/camera_info", ns, d_frame, DEPTH)
            bag.camera_info("/camera/aligned_depth_to_color/camera_info", ns, c_frame, COLOR)
            bag.camera_info("/camera/infra1/camera_info", ns, "camera_infra1_optical_frame", DEPTH)


@pytest.mark.parametrize(("version", "name"), [(1, "rs2.bag"), (2, "rs2")])
def test_realsense2_layout_prefers_aligned_depth(tmp_path: Path, version: int, name: str) -> None:
    frames = _frames(np.random.default_rng(3))
    path = tmp_path / name
    _realsense2_bag(path, version, frames)
    info, colors, depths = _read_all(path)
    assert info.format == f"ros{version}"
    assert info.color.topic == "/camera/color/image_raw"
    assert info.depth.topic == "/camera/aligned_depth_to_color/image_raw"
    assert info.depth_registered
    assert info.depth_to_color.is_identity
    assert info.depth.intrinsics == COLOR
    for (color, _), got in zip(frames, colors, strict=True):
        np.testing.assert_array_equal(got.image, color)
    assert depths[0].image.shape == (COLOR.height, COLOR.width)


@pytest.mark.parametrize(
    "topic", ["camera/depth/image_rect_raw", "/camera/depth/image_rect_raw/compressedDepth"]
)
def test_depth_topic_override_chains_the_tf_tree(tmp_path: Path, topic: str) -> None:
    """Optical frames hang off body frames with the driver's rotation; the depth-to-color
    transform is the color body pose chained through camera_link, four hops."""
    frames = _frames(np.random.default_rng(4))
    path = tmp_path / "rs2.bag"
    _realsense2_bag(path, 1, frames)
    info, _, depths = _read_all(path, depth_topic=topic)
    assert info.depth.topic == "/" + topic.lstrip("/")
    assert info.depth.intrinsics == DEPTH
    assert not info.depth_registered
    optical = _pose([-np.pi / 2, 0, -np.pi / 2], [0, 0, 0])
    color_body = _pose([0.01, 0.02, 0.0], [0.0, 0.015, 0.0])
    # depth optical -> link = optical; link -> color optical = (color_body @ optical)^-1.
    expected = np.linalg.inv(color_body @ optical) @ optical
    np.testing.assert_allclose(info.depth_to_color.rotation, expected[:3, :3], atol=1e-12)
    np.testing.assert_allclose(info.depth_to_color.translation, expected[:3, 3], atol=1e-12)
    np.testing.assert_array_equal(depths[2].image, frames[2][1])


def test_color_topic_override_decodes_jpeg(tmp_path: Path) -> None:
    frames = _frames(np.random.default_rng(5))
    path = tmp_path / "rs2"
    _realsense2_bag(path, 2, frames)
    info, colors, _ = _read_all(path, color_topic="/camera/color/image_raw/compressed")
    assert info.color.topic == "/camera/color/image_raw/compressed"
    assert info.color.intrinsics == COLOR  # the camera_info of .../image_raw
    jpeg = cv2.imencode(".jpg", frames[1][0][..., ::-1])[1]
    np.testing.assert_array_equal(colors[1].image, cv2.imdecode(jpeg, cv2.IMREAD_COLOR)[..., ::-1])


def test_unknown_or_wrong_kind_topic_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "rs2.bag"
    _realsense2_bag(path, 1, _frames(np.random.default_rng(6), 2))
    with pytest.raises(
        RecordingError, match=r"no image topic /nope .*/camera/infra1/image_rect_raw"
    ):
        open_recording(path, depth_topic="/nope")
    with pytest.raises(RecordingError, match="holds depth, not color"):
        open_recording(path, color_topic="/camera/depth/image_rect_raw")


def test_realsense_camera_r200_layout_with_two_hop_tf(tmp_path: Path) -> None:
    """ROS1 realsense_camera names; a tf tree whose edges point both ways: depth optical is a
    child of camera_link, camera_link a child of the color optical frame."""
    frames = _frames(np.random.default_rng(7))
    link_from_depth = _pose([0.1, -0.2, 0.3], [0.01, 0.02, 0.03])  # pose of depth in link
    color_from_link = _pose([-0.05, 0.04, 0.02], [0.025, -0.01, 0.004])  # pose of link in color
    path = tmp_path / "r200.bag"
    with Bag(path, 1) as bag:
        bag.tf(
            "/tf_static",
            STAMPS_NS[0],
            [
                ("camera_link", "camera_depth_optical_frame", link_from_depth),
                ("camera_rgb_optical_frame", "camera_link", color_from_link),
            ],
        )
        for ns, (color, depth) in zip(STAMPS_NS, frames, strict=False):
            bag.image("/camera/color/image_raw", ns, "camera_rgb_optical_frame", color, "rgb8")
            bag.image("/camera/depth/image_raw", ns, "/camera_depth_optical_frame", depth, "16UC1")
            bag.image("/camera/ir/image_raw", ns, "camera_ir_optical_frame", depth, "mono16")
            bag.camera_info("/camera/color/camera_info", ns, "camera_rgb_optical_frame", COLOR)
            bag.camera_info("/camera/depth/camera_info", ns, "camera_depth_optical_frame", DEPTH)
            bag.camera_info("/camera/ir/camera_info", ns, "camera_ir_optical_frame", DEPTH)
    info, colors, depths = _read_all(path)
    assert (info.color.topic, info.depth.topic) == (
        "/camera/color/image_raw",
        "/camera/depth/image_raw",
    )
    expected = color_from_link @ link_from_depth
    np.testing.assert_allclose(info.depth_to_color.rotation, expected[:3, :3], atol=1e-12)
    np.testing.assert_allclose(info.depth_to_color.translation, expected[:3, 3], atol=1e-12)
    points = np.array([[0.1, -0.2, 1.5], [0.0, 0.0, 0.7]])
    homogeneous = np.c_[points, np.ones(2)] @ expected.T
    np.testing.assert_allclose(info.depth_to_color.apply(points), homogeneous[:, :3], atol=1e-12)
    assert [c.timestamp for c in colors] == [ns / 1e9 for ns in STAMPS_NS]
    np.testing.assert_array_equal(depths[3].image, frames[3][1])


def test_dynamic_tf_and_32fc1_metres_in_mcap(tmp_path: Path) -> None:
    frames = _frames(np.random.default_rng(8))
    pose = _pose([0.0, 0.05, 0.0], [0.05, 0.0, 0.0])
    storage = tmp_path / "bag"
    with Bag(storage, 2, storage=StoragePlugin.MCAP) as bag:
        for ns, (color, depth) in zip(STAMPS_NS, frames, strict=False):
            bag.tf("/tf", ns, [("rgb_optical", "depth_optical", pose)])
            metres = depth.astype(np.float32) / 1000
            bag.image("/cam/rgb/image_color", ns, "rgb_optical", color[..., ::-1], "bgr8")
            bag.image("/cam/depth/image", ns, "depth_optical", metres, "32FC1")
            bag.camera_info("/cam/rgb/camera_info", ns, "rgb_optical", COLOR)
            bag.camera_info("/cam/depth/camera_info", ns, "depth_optical", DEPTH)
    mcap = storage / "bag.mcap"
    assert detect_format(mcap) == "ros2"
    info, colors, depths = _read_all(mcap)
    assert info.depth_units == 1.0
    assert info.depth.encoding == "32FC1"
    np.testing.assert_allclose(info.depth_to_color.translation, [0.05, 0, 0], atol=1e-15)
    np.testing.assert_array_equal(colors[0].image, frames[0][0])
    assert depths[0].image.dtype == np.float32
    np.testing.assert_array_equal(depths[1].image, frames[1][1].astype(np.float32) / 1000)


def test_compressed_color_and_compressed_depth(tmp_path: Path) -> None:
    """PNG color and compressedDepth (12-byte header + 16-bit PNG, or 32FC1 as quantized
    inverse depth) decode losslessly; same frame ids mean registered depth."""
    rng = np.random.default_rng(9)
    frames = _frames(rng)
    registered = [
        rng.integers(300, 9000, (COLOR.height, COLOR.width), dtype=np.uint16) for _ in frames
    ]
    a, b = 100.0 * 10.0, -100.0  # compressed_depth_image_transport: quantization 100, max 10 m
    path = tmp_path / "compressed.bag"
    with Bag(path, 1) as bag:
        for ns, (color, _), depth in zip(STAMPS_NS, frames, registered, strict=False):
            png = cv2.imencode(".png", color[..., ::-1])[1].tobytes()
            header = np.array([0], "<i4").tobytes() + np.array([0.0, 0.0], "<f4").tobytes()
            depth_png = header + cv2.imencode(".png", depth)[1].tobytes()
            inverse = np.rint(a / (depth / 1000.0) + b).astype(np.uint16)
            inverse[:2] = 0  # invalid
            inverse_png = np.array([0], "<i4").tobytes() + np.array([a, b], "<f4").tobytes()
            inverse_png += cv2.imencode(".png", inverse)[1].tobytes()
            frame = "cam_optical"
            bag.compressed(
                "/cam/color/image_raw/compressed", ns, frame, "rgb8; png compressed bgr8", png
            )
            bag.compressed(
                "/cam/depth/image_raw/compressedDepth",
                ns,
                frame,
                "16UC1; compressedDepth",
                depth_png,
            )
            bag.compressed(
                "/cam/depth_float/image/compressedDepth",
                ns,
                frame,
                "32FC1; compressedDepth png",
                inverse_png,
            )
            bag.camera_info("/cam/color/camera_info", ns, frame, COLOR)
            bag.camera_info("/cam/depth/camera_info", ns, frame, COLOR)
            bag.camera_info("/cam/depth_float/camera_info", ns, frame, COLOR)
    info, colors, depths = _read_all(path)
    assert info.depth.topic == "/cam/depth/image_raw/compressedDepth"
    assert info.depth_registered and info.depth_to_color.is_identity
    for (color, _), depth, got_color, got_depth in zip(
        frames, registered, colors, depths, strict=True
    ):
        np.testing.assert_array_equal(got_color.image, color)
        np.testing.assert_array_equal(got_depth.image, depth)
    info, _, depths = _read_all(path, depth_topic="/cam/depth_float/image/compressedDepth")
    assert info.depth_units == 1.0
    got = depths[0].image
    assert np.isnan(got[:2]).all()
    quantized = np.rint(a / (registered[0][2:] / 1000.0) + b)
    np.testing.assert_allclose(got[2:], a / (quantized - b), rtol=1e-6)
    np.testing.assert_allclose(got[2:], registered[0][2:] / 1000.0, rtol=0.05)


def test_missing_tf_assumes_identity_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    frames = _frames(np.random.default_rng(10), 2)
    path = tmp_path / "notf.bag"
    with Bag(path, 1) as bag:
        for ns, (color, depth) in zip(STAMPS_NS, frames, strict=False):
            bag.image("/a/color/image_raw", ns, "color_frame", color, "rgb8")
            bag.image("/a/depth/image_raw", ns, "depth_frame", depth, "16UC1")
            bag.camera_info("/a/color/camera_info", ns, "color_frame", COLOR)
            bag.camera_info("/a/depth/camera_info", ns, "depth_frame", DEPTH)
    with caplog.at_level(logging.WARNING, logger="lightest.recordings.ros_tf"):
        info, _, _ = _read_all(path)
    assert info.depth_to_color.is_identity and not info.depth_registered
    assert "no tf between 'depth_frame' and 'color_frame'" in caplog.text


def test_unset_header_stamps_fall_back_to_bag_time(tmp_path: Path) -> None:
    frames = _frames(np.random.default_rng(11), 3)
    path = tmp_path / "nostamp.bag"
    with Bag(path, 1) as bag:
        for i, (color, depth) in enumerate(frames):
            ns = 5_000_000_000 + i * 50_000_000
            bag.image("/c/color/image_raw", ns, "f", color, "rgb8", stamp_ns=0)
            bag.image("/c/depth/image_raw", ns, "f", depth, "16UC1", stamp_ns=0)
            bag.camera_info("/c/color/camera_info", ns, "f", COLOR)
            bag.camera_info("/c/depth/camera_info", ns, "f", DEPTH)
    info, colors, _ = _read_all(path)
    assert [c.timestamp for c in colors] == [5.0, 5.05, 5.1]
    assert info.color.fps == 20.0


# --- bad input ------------------------------------------------------------------------------


def _simple_bag(path: Path, **overrides: Any) -> None:
    """One color and one depth frame; ``overrides`` replace the depth encoding or shapes."""
    color = np.zeros((COLOR.height, COLOR.width, 3), np.uint8)
    depth = overrides.get("depth", np.ones((DEPTH.height, DEPTH.width), np.uint16))
    with Bag(path, 1) as bag:
        bag.image("/x/color/image_raw", STAMPS_NS[0], "c", color, "rgb8")
        if overrides.get("with_depth", True):
            bag.image(
                "/x/depth/image_raw", STAMPS_NS[0], "c", depth, overrides.get("encoding", "16UC1")
            )
        bag.camera_info(
            "/x/color/camera_info", STAMPS_NS[0], "c", overrides.get("color_info", COLOR)
        )
        if overrides.get("depth_info", True):
            bag.camera_info("/x/depth/camera_info", STAMPS_NS[0], "c", DEPTH)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            {"depth": np.ones((10, 12), np.uint16)},
            r"images are 12x10 but the camera_info says 40x30",
        ),
        (
            {"encoding": "yuv422"},
            r"no depth image topic; name one with --depth-topic \(image topics: "
            r"/x/color/image_raw \(rgb8\), /x/depth/image_raw \(yuv422\)\)$",
        ),
        ({"with_depth": False}, r"no depth image topic"),
        ({"depth_info": False}, r"/x/depth/image_raw: no /x/depth/camera_info"),
        (
            {"color_info": Intrinsics(100_000, 48, 1.0, 1.0, 0.0, 0.0)},
            r"absurd image size 100000x48",
        ),
    ],
)
def test_bad_bags_raise_recording_error(
    tmp_path: Path, overrides: dict[str, Any], message: str
) -> None:
    path = tmp_path / "bad.bag"
    _simple_bag(path, **overrides)
    with pytest.raises(RecordingError, match=message) as info:
        open_recording(path)
    assert info.value.path == path


def test_unsupported_encoding_of_a_chosen_topic(tmp_path: Path) -> None:
    path = tmp_path / "bad.bag"
    _simple_bag(
        path, encoding="yuv422", depth=np.ones((DEPTH.height, DEPTH.width // 2, 2), np.uint8)
    )
    with pytest.raises(
        RecordingError, match=r"/x/depth/image_raw: unsupported image encoding 'yuv422'"
    ):
        open_recording(path, depth_topic="/x/depth/image_raw")


def test_truncated_and_bit_flipped_bags_only_raise_recording_error(tmp_path: Path) -> None:
    """A hundred deterministic corruptions of a small ROS1 bag: whatever breaks, reading
    either succeeds or raises RecordingError."""
    original = tmp_path / "small.bag"
    write_recording(original, _content(_frames(np.random.default_rng(12), 3)), fmt="ros1")
    data = original.read_bytes()
    rng = np.random.default_rng(13)
    outcomes = {"ok": 0, "error": 0}
    for variant in range(100):
        corrupt = bytearray(data)
        if variant < 40:
            corrupt = corrupt[: int(rng.integers(1, len(data)))]
        else:
            for position in rng.integers(0, len(data), size=int(rng.integers(1, 8))):
                corrupt[position] ^= 1 << int(rng.integers(0, 8))
        path = tmp_path / f"variant{variant}.bag"
        path.write_bytes(bytes(corrupt))
        try:
            with open_recording(path) as recording:
                list(recording.frames())
                list(recording.source.depth_images())
        except RecordingError as err:
            assert str(path) in str(err) and "\n" not in str(err)
            outcomes["error"] += 1
        else:
            outcomes["ok"] += 1
        path.unlink()
    assert outcomes["error"] >= 40  # every truncation at least


def test_not_a_bag_file_name(tmp_path: Path) -> None:
    path = tmp_path / "recording.rosbag"
    write_recording(tmp_path / "r.bag", _content(_frames(np.random.default_rng(14), 1)), fmt="ros1")
    (tmp_path / "r.bag").rename(path)
    with pytest.raises(RecordingError, match=r"must be named \*\.bag"):
        open_recording(path)
