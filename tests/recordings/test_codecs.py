"""Corrupt PNG and JPEG frames: an error naming the frame, and nothing from libpng or libjpeg
on the process's stderr."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from recording_content import read_all
from rosbags.typesys import Stores, get_typestore

from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import RecordingContent, SourceInfo, StampedImage, StreamInfo
from lightest.recordings.codecs import CorruptImageError, _libjpeg_warnings, decode_image
from lightest.recordings.folders import write_folder
from lightest.recordings.librealsense_ros2 import write_librealsense_ros2

REPO = Path(__file__).resolve().parents[2]
CAMERA = Intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5)
COLOR_TOPIC = "/device_0/sensor_1/Color_0/image/data/compressed"
FRAMES = 4
#: Reads every frame of a recording in a fresh process; a RecordingError goes to stdout.
READ_ALL = """
import sys
from pathlib import Path
from lightest.recordings import RecordingError, open_recording
source = open_recording(Path(sys.argv[1])).source
try:
    for images in (source.color_images(), source.depth_images()):
        for _ in images:
            pass
except RecordingError as err:
    print(err)
finally:
    source.close()
"""


def _content() -> RecordingContent:
    """Smooth color (as a camera sees) with noise, and depth, so JPEG has real scan data."""
    rng = np.random.default_rng(5)
    ramp = np.linspace(0, 200, CAMERA.width)[None, :, None]
    pairs = []
    for i in range(FRAMES):
        color = (ramp + rng.random((CAMERA.height, CAMERA.width, 3)) * 40).astype(np.uint8)
        depth = rng.integers(500, 4000, (CAMERA.height, CAMERA.width), np.uint16)
        pairs.append((StampedImage(1.0 + i / 30, color), StampedImage(1.0 + i / 30, depth)))
    info = SourceInfo(
        format="synthetic",
        color=StreamInfo("color", "rgb8", CAMERA, FRAMES, 30.0),
        depth=StreamInfo("depth", "z16", CAMERA, FRAMES, 30.0),
        depth_to_color=Extrinsics(),
        depth_units=0.001,
    )
    return RecordingContent(info, iter(pairs))


def _damaged(stream: bytes) -> bytes:
    """``stream`` with 16 bytes in its middle inverted: inside a JPEG's scan data or a PNG's
    IDAT chunk, away from the headers."""
    middle = len(stream) // 2
    return (
        stream[:middle]
        + bytes(b ^ 0xFF for b in stream[middle : middle + 16])
        + stream[middle + 16 :]
    )


def _read_in_subprocess(path: Path) -> tuple[str, str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-c", READ_ALL, str(path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=True,
    )
    return done.stdout.strip(), done.stderr


def _color_messages(path: Path) -> list[tuple[int, bytes]]:
    with sqlite3.connect(path) as db:
        return db.execute(
            "SELECT messages.id, data FROM messages JOIN topics ON topic_id = topics.id "
            "WHERE name = ? ORDER BY timestamp",
            (COLOR_TOPIC,),
        ).fetchall()


def _db3(path: Path) -> Path:
    write_librealsense_ros2(path, _content(), color_codec="jpeg")
    return path


def test_corrupt_jpeg_frame_in_db3_is_an_error_naming_it(tmp_path: Path) -> None:
    path = _db3(tmp_path / "jpeg.db3")
    row, data = _color_messages(path)[2]
    start, end = data.index(b"\xff\xd8"), data.rindex(b"\xff\xd9") + 2
    with sqlite3.connect(path) as db:
        damaged = data[:start] + _damaged(data[start:end]) + data[end:]
        db.execute("UPDATE messages SET data = ? WHERE id = ?", (damaged, row))
    out, err = _read_in_subprocess(path)
    assert out.startswith(f"{path}: bad Color frame 2: corrupt JPEG data (libjpeg: Corrupt JPEG")
    assert "\n" not in out
    assert err == ""


def test_clean_jpeg_db3_decodes_as_opencv_does(tmp_path: Path) -> None:
    """The checks change no pixel: each frame is cv2.imdecode's image of the stored JPEG."""
    path = _db3(tmp_path / "jpeg.db3")
    types = get_typestore(Stores.ROS2_HUMBLE)
    colors, _ = read_all(path)
    stored = [
        types.deserialize_cdr(data, "sensor_msgs/msg/CompressedImage").data
        for _, data in _color_messages(path)
    ]
    assert len(colors) == len(stored) == FRAMES
    for color, jpeg in zip(colors, stored, strict=True):
        expected = cv2.imdecode(np.asarray(jpeg, np.uint8), cv2.IMREAD_COLOR_RGB)
        assert color.image.dtype == expected.dtype
        np.testing.assert_array_equal(color.image, expected)


@pytest.mark.parametrize("stream", ["rgb", "depth"])
def test_corrupt_png_in_tum_folder_is_an_error_naming_the_file(tmp_path: Path, stream: str) -> None:
    write_folder(tmp_path / "tum", _content(), layout="tum")
    file = sorted((tmp_path / "tum" / stream).iterdir())[1]
    file.write_bytes(_damaged(file.read_bytes()))
    out, err = _read_in_subprocess(tmp_path / "tum")
    assert out.startswith(f"{file}: not a readable PNG or JPEG image (corrupt PNG data (CRC error")
    assert err == ""


def test_corrupt_jpeg_in_redwood_folder_is_an_error_naming_the_file(tmp_path: Path) -> None:
    folder = tmp_path / "redwood"
    write_folder(folder, _content(), layout="redwood")
    for png in sorted((folder / "color").iterdir()):
        assert cv2.imwrite(str(png.with_suffix(".jpg")), cv2.imread(str(png)))
        png.unlink()
    file = sorted((folder / "color").iterdir())[3]
    file.write_bytes(_damaged(file.read_bytes()))
    out, err = _read_in_subprocess(folder)
    assert out.startswith(f"{file}: not a readable PNG or JPEG image (corrupt JPEG data")
    assert err == ""


def test_truncated_png_is_corrupt() -> None:
    png = cv2.imencode(".png", np.zeros((8, 8), np.uint16))[1]
    with pytest.raises(CorruptImageError, match="no IEND chunk"):
        decode_image(png[:-6], cv2.IMREAD_UNCHANGED)


def test_other_output_while_decoding_goes_on_to_stderr(capfd: pytest.CaptureFixture[str]) -> None:
    """What another thread writes to fd 2 during a decode is passed on, not taken for a
    libjpeg warning nor lost."""
    warnings: list[str] = []
    with _libjpeg_warnings(warnings):
        os.write(2, b"progress 50%\nCorrupt JPEG data: 3 extraneous bytes before marker 0xd9\n")
    assert warnings == ["Corrupt JPEG data: 3 extraneous bytes before marker 0xd9"]
    assert capfd.readouterr().err == "progress 50%\n"
