"""One entry point for writing recordings in every format ``lightest synth`` offers."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pathlib import Path

    from lightest.recordings.source import RecordingContent

#: ``--format`` names: librealsense ROS2 (SDK 2.55+), librealsense ROS1 (SDK <= 2.54), the
#: ROS1 ``realsense_camera`` driver's layout, the ROS2 ``realsense2_camera`` layout, TUM RGB-D.
WRITE_FORMATS = ("db3", "bag", "ros1", "ros2", "folder")

#: File or folder name a writer gives a recording of each format.
RECORDING_NAMES = {
    "db3": "recording.db3",
    "bag": "recording.bag",
    "ros1": "recording_ros1.bag",
    "ros2": "recording_ros2",
    "folder": "recording_tum",
}


def write_recording(
    path: Path, content: RecordingContent, *, fmt: str, color_codec: str = "png"
) -> None:
    """Write ``content`` to ``path`` atomically (a temporary sibling, then a rename).

    ``color_codec`` ("png" or "jpeg") applies to the compressed ``db3`` format only.
    """
    if color_codec != "png" and fmt != "db3":
        msg = f"--color-codec {color_codec} needs --format db3"
        raise ValueError(msg)
    if fmt == "db3":
        from lightest.recordings.librealsense_ros2 import write_librealsense_ros2

        write_librealsense_ros2(path, content, color_codec=color_codec)
    elif fmt == "bag":
        from lightest.recordings.librealsense_ros1 import write_librealsense_ros1

        write_librealsense_ros1(path, content)
    elif fmt in ("ros1", "ros2"):
        from lightest.recordings.ros_writer import write_ros_bag

        layout = "realsense_camera" if fmt == "ros1" else "realsense2_camera"
        write_ros_bag(path, content, version=int(fmt[-1]), layout=layout)
    elif fmt == "folder":
        from lightest.recordings.folders import write_folder

        write_folder(path, content, layout="tum")
    else:
        msg = f"unknown recording format {fmt!r} (choose from {', '.join(WRITE_FORMATS)})"
        raise ValueError(msg)
