"""The depth-to-color extrinsics of a generic ROS bag, chained through its tf tree."""

from __future__ import annotations

import logging
from contextlib import closing
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from lightest.interfaces import Extrinsics
from lightest.recordings.errors import RecordingError
from lightest.recordings.ros_topics import frame_name, topic_connections

if TYPE_CHECKING:
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    from lightest.recordings.ros_topics import Topic

log = logging.getLogger(__name__)

TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF_MESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms"
#: Static transforms first: they are complete after a few messages, /tf may be long.
TF_TOPICS = ("/tf_static", "/tf")


def depth_to_color_from_tf(
    path: Path, reader: AnyReader, color: Topic, depth: Topic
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
            connections = topic_connections(self._reader, topic)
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
            parent, child = frame_name(stamped.header.frame_id), frame_name(stamped.child_frame_id)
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
