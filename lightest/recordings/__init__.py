"""Readers (and writers) of RGB-D recordings: librealsense bags, ROS bags, image folders.

``open_recording`` detects the format and returns a :class:`Recording` that streams
:class:`~lightest.interfaces.RGBDFrame` with depth registered to the color camera. A corrupt
frame (a PNG CRC error, a libjpeg warning) stops the read with a :class:`RecordingError`
naming the frame, never a silently damaged image (see :mod:`lightest.recordings.codecs`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from lightest.recordings.detect import detect_format, single_bag
from lightest.recordings.errors import RecordingError
from lightest.recordings.recording import Recording
from lightest.recordings.registration import DepthRegistration
from lightest.recordings.source import RecordingContent, SourceInfo, StampedImage, StreamInfo
from lightest.recordings.writers import RECORDING_NAMES, WRITE_FORMATS, write_recording

if TYPE_CHECKING:
    from lightest.recordings.source import Source

__all__ = [
    "RECORDING_NAMES",
    "WRITE_FORMATS",
    "DepthRegistration",
    "Recording",
    "RecordingContent",
    "RecordingError",
    "SourceInfo",
    "StampedImage",
    "StreamInfo",
    "open_recording",
    "open_source",
    "write_recording",
]


def open_source(path: str | Path, **options: Any) -> Source:
    """The format reader for ``path``; ``options``: ``color_topic``, ``depth_topic``."""
    path = Path(path)
    fmt = detect_format(path)
    path = single_bag(path) or path
    if fmt == "librealsense-ros1":
        from lightest.recordings.librealsense_ros1 import open_librealsense_ros1

        return open_librealsense_ros1(path)
    if fmt == "librealsense-ros2":
        from lightest.recordings.librealsense_ros2 import open_librealsense_ros2

        return open_librealsense_ros2(path)
    if fmt in ("ros1", "ros2"):
        from lightest.recordings.ros_generic import open_ros_bag

        return open_ros_bag(
            path, color_topic=options.get("color_topic"), depth_topic=options.get("depth_topic")
        )
    from lightest.recordings.folders import open_folder

    return open_folder(path, layout=fmt)


def open_recording(path: str | Path, **options: Any) -> Recording:
    """Open any supported recording read-only. Raises :class:`RecordingError`."""
    return Recording(open_source(path, **options))
