"""Which reader a recording needs, from its bytes and topic names; anything else is refused
with a one-line RecordingError naming the path."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import (
    RECORDING_NAMES,
    RecordingContent,
    RecordingError,
    SourceInfo,
    StampedImage,
    StreamInfo,
    open_recording,
    write_recording,
)
from lightest.recordings.detect import detect_format
from lightest.recordings.folders import write_folder

CAMERA = Intrinsics(8, 6, 8.0, 8.0, 3.5, 2.5)
#: What each writer's output is detected as: librealsense layouts from their topic names.
WRITTEN_AS = {
    "db3": "librealsense-ros2",
    "bag": "librealsense-ros1",
    "ros1": "ros1",
    "ros2": "ros2",
    "folder": "tum",
}


def _content() -> RecordingContent:
    rng = np.random.default_rng(0)
    info = SourceInfo(
        format="synthetic",
        color=StreamInfo("color", "rgb8", CAMERA, 2, 30.0),
        depth=StreamInfo("depth", "z16", CAMERA, 2, 30.0),
        depth_to_color=Extrinsics(),
        depth_units=0.001,
    )
    frames = [
        (
            StampedImage(t, rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)),
            StampedImage(t, rng.integers(1, 3000, (6, 8), dtype=np.uint16)),
        )
        for t in (0.0, 1 / 30)
    ]
    return RecordingContent(info, frames)


@pytest.mark.parametrize("fmt", sorted(WRITTEN_AS))
def test_each_written_format_is_detected(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / RECORDING_NAMES[fmt]
    write_recording(path, _content(), fmt=fmt)
    assert detect_format(path) == WRITTEN_AS[fmt]


def test_redwood_folder_and_mcap_file(tmp_path: Path) -> None:
    write_folder(tmp_path / "redwood", _content(), layout="redwood")
    assert detect_format(tmp_path / "redwood") == "redwood"
    mcap = tmp_path / "bag.mcap"
    mcap.write_bytes(b"\x89MCAP0\r\n" + bytes(32))
    assert detect_format(mcap) == "ros2"


def test_the_bytes_decide_not_the_suffix(tmp_path: Path) -> None:
    write_recording(tmp_path / "r.bag", _content(), fmt="ros1")
    renamed = tmp_path / "r.db3"
    (tmp_path / "r.bag").rename(renamed)
    assert detect_format(renamed) == "ros1"


def test_a_folder_holding_one_bag_is_that_bag(tmp_path: Path) -> None:
    folder = tmp_path / "take"
    folder.mkdir()
    write_recording(folder / "recording.db3", _content(), fmt="db3")
    assert detect_format(folder) == "librealsense-ros2"
    shutil.copy(folder / "recording.db3", folder / "second.db3")
    with pytest.raises(RecordingError, match="folder is not a recording"):
        detect_format(folder)


@pytest.mark.parametrize(
    ("name", "data", "problem"),
    [
        ("notes.bag", b"hello, not a bag", "not a recording"),
        ("empty.db3", b"", "not a recording"),
        ("broken.bag", b"#ROSBAG V2.0\n" + bytes(64), "corrupt ROS1 bag"),
        ("broken.db3", b"SQLite format 3\x00" + bytes(64), "not a ROS2 bag database"),
    ],
    ids=["text", "empty", "ros1-header-only", "sqlite-header-only"],
)
def test_a_junk_file_is_a_recording_error_naming_it(
    tmp_path: Path, name: str, data: bytes, problem: str
) -> None:
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(RecordingError, match=problem) as raised:
        detect_format(path)
    assert raised.value.path == path
    assert str(raised.value).startswith(f"{path}: ") and "\n" not in str(raised.value)


def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such file or directory"):
        detect_format(tmp_path / "nowhere.bag")


def test_empty_folder_is_not_a_recording(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="folder is not a recording"):
        open_recording(tmp_path)
