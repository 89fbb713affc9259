"""Which reader a path needs, decided from its bytes and topic names, never its suffix."""

from __future__ import annotations

import sqlite3
import struct
from pathlib import Path

from lightest.recordings.errors import RecordingError

ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
MCAP_MAGIC = b"\x89MCAP"
#: librealsense names every topic of its recordings under the device.
LIBREALSENSE_PREFIX = "/device_0/"


def detect_format(path: Path) -> str:
    """One of ``librealsense-ros1``, ``librealsense-ros2``, ``ros1``, ``ros2``, ``tum``,
    ``redwood``."""
    try:
        exists, folder = path.exists(), path.is_dir()
    except OSError as err:  # a name too long, a loop of links: not just missing
        raise RecordingError(path, f"cannot be looked up ({err.strerror})") from err
    if not exists:
        raise RecordingError(path, "no such file or directory")
    if folder:
        return _detect_folder(path)
    try:
        with path.open("rb") as stream:
            head = stream.read(16)
    except OSError as err:
        raise RecordingError(path, f"cannot be read ({err.strerror})") from err
    if head.startswith(ROS1_MAGIC):
        topics = ros1_topics(path)
        return "librealsense-ros1" if _is_librealsense(topics) else "ros1"
    if head.startswith(SQLITE_MAGIC):
        topics = db3_topics(path)
        return "librealsense-ros2" if _is_librealsense(topics) else "ros2"
    if head.startswith(MCAP_MAGIC):
        return "ros2"
    raise RecordingError(path, "not a recording (no ROS1 bag, ROS2 bag or image folder)")


def _detect_folder(path: Path) -> str:
    if (path / "metadata.yaml").is_file():
        return "ros2"
    if (path / "rgb.txt").is_file() and (path / "depth.txt").is_file():
        return "tum"
    if (path / "color").is_dir() and (path / "depth").is_dir():
        return "redwood"
    inner = single_bag(path)
    if inner is not None:
        return detect_format(inner)
    raise RecordingError(
        path,
        "folder is not a recording (expected a ROS2 bag, a TUM RGB-D folder with rgb.txt and "
        "depth.txt, or an Open3D/Redwood folder with color/ and depth/)",
    )


def single_bag(path: Path) -> Path | None:
    """The one ``.db3`` or ``.bag`` file of a folder that holds a single recording file."""
    if not path.is_dir() or (path / "metadata.yaml").is_file():
        return None
    bags = sorted([*path.glob("*.db3"), *path.glob("*.bag")])
    return bags[0] if len(bags) == 1 else None


def _is_librealsense(topics: list[str]) -> bool:
    return any(topic.startswith(LIBREALSENSE_PREFIX) for topic in topics)


def ros1_topics(path: Path) -> list[str]:
    from rosbags.rosbag1 import Reader, ReaderError

    try:
        with Reader(path) as reader:
            return [connection.topic for connection in reader.connections]
    except (ReaderError, AssertionError, ValueError, KeyError, OSError, struct.error) as err:
        # rosbags' ROS1 reader asserts on some corrupt records and decodes names as UTF-8;
        # a corrupt index position makes it seek outside the file (OSError).
        raise RecordingError(path, f"corrupt ROS1 bag ({err or type(err).__name__})") from err


def db3_topics(path: Path) -> list[str]:
    try:
        with sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True) as db:
            # A corrupt row may hold NULL or a number for a name.
            query = "SELECT name FROM topics WHERE typeof(name) = 'text'"
            return [row[0] for row in db.execute(query)]
    except (sqlite3.Error, UnicodeDecodeError) as err:
        raise RecordingError(path, f"not a ROS2 bag database ({err})") from err
