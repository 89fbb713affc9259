"""Writing RGB-D content as a ROS1 or ROS2 bag in the layout of a camera driver."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from lightest.atomic import atomic_path
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings.folders import quantize_depth
from lightest.recordings.ros_images import image_size
from lightest.recordings.ros_tf import TF_MESSAGE, TF_MESSAGE_MSG
from lightest.recordings.ros_topics import CAMERA_INFO, IMAGE, camera_info_topic

if TYPE_CHECKING:
    from collections.abc import Iterable
    from pathlib import Path

    import numpy.typing as npt

    from lightest.recordings.source import RecordingContent, SourceInfo, StampedImage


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
        names += [camera_info_topic(name) for name in names]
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
                self._send(camera_info_topic(topic), ns, self._camera_info(header, intrinsics))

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
        size = f"{intrinsics.width}x{intrinsics.height}"
        msg = f"{name} image {image_size(image)} does not match its {size}"
        raise ValueError(msg)
