"""librealsense ROS2 .db3: read what SDK 2.59 recorded, write what SDK 2.59 plays back."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sqlite3
import subprocess
from pathlib import Path

import numpy as np
import pytest
from recording_content import played_intrinsics, random_content, read_all
from rosbags.typesys import Stores, get_typestore

from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import (
    RecordingContent,
    RecordingError,
    SourceInfo,
    StampedImage,
    open_recording,
)
from lightest.recordings.detect import detect_format
from lightest.recordings.librealsense_common import as_float32, rotation_from_quaternion
from lightest.recordings.librealsense_ros2 import open_librealsense_ros2, write_librealsense_ros2
from lightest.recordings.ros_images import decode_compressed

REPO = Path(__file__).resolve().parents[2]
FIXTURE = REPO / "tests/fixtures/librealsense/rs259.db3"
EXPECTED = np.load(FIXTURE.with_suffix(".npz"))
PLAYBACK = REPO / "tools/realsense/playback.py"
RS259_PYTHON = REPO / ".venv/bin/python"
TYPES = get_typestore(Stores.ROS2_HUMBLE)


def edited_copy(dst: Path, *statements: str, src: Path = FIXTURE) -> Path:
    shutil.copy(src, dst)
    with sqlite3.connect(dst) as db:
        for statement in statements:
            db.execute(statement)
    return dst


def test_fixture_matches_what_librealsense_recorded() -> None:
    source = open_librealsense_ros2(FIXTURE)
    info = source.info
    colors, depths = list(source.color_images()), list(source.depth_images())
    source.close()

    assert info.format == "librealsense-ros2"
    assert info.color.topic == "/device_0/sensor_1/Color_0/image/data/compressed"
    assert info.depth.topic == "/device_0/sensor_0/Depth_0/image/data/compressedDepth"
    np.testing.assert_array_equal(np.stack([c.image for c in colors]), EXPECTED["color"])
    np.testing.assert_array_equal(np.stack([d.image for d in depths]), EXPECTED["depth"])
    # The device timestamps of the frame metadata, exactly as librealsense plays them back.
    assert [c.timestamp for c in colors] == EXPECTED["color_timestamps"].tolist()
    assert [d.timestamp for d in depths] == EXPECTED["depth_timestamps"].tolist()
    assert info.color.intrinsics == played_intrinsics(EXPECTED, "played_color")
    assert info.depth.intrinsics == played_intrinsics(EXPECTED, "played_depth")
    assert info.color.intrinsics.model == "inverse_brown_conrady"
    assert info.depth_units == float(EXPECTED["depth_units"])
    assert np.float32(info.depth_units) == np.float32(EXPECTED["played_depth_units"])
    # 2.59 prints the extrinsics with 6 decimals: 5e-7 of the truth.
    np.testing.assert_allclose(
        info.depth_to_color.rotation, EXPECTED["built_rotation"], rtol=0, atol=5e-7
    )
    np.testing.assert_allclose(
        info.depth_to_color.translation, EXPECTED["built_translation"], rtol=0, atol=5e-7
    )
    np.testing.assert_allclose(
        info.depth_to_color.rotation, EXPECTED["played_rotation"], rtol=0, atol=1e-7
    )
    np.testing.assert_allclose(
        info.depth_to_color.translation, EXPECTED["played_translation"], rtol=0, atol=1e-7
    )
    assert (info.color.count, info.depth.count) == (5, 5)
    assert (info.color.fps, info.depth.fps) == (30.0, 30.0)
    assert info.device == {"Name": "lightest fixture camera", "Serial Number": "000000000001"}


def test_open_recording_detects_and_registers() -> None:
    assert detect_format(FIXTURE) == "librealsense-ros2"
    with open_recording(FIXTURE) as recording:
        frames = list(recording.frames())
    assert [f.timestamp for f in frames] == EXPECTED["color_timestamps"].tolist()
    np.testing.assert_array_equal(np.stack([f.color for f in frames]), EXPECTED["color"])
    valid = np.concatenate([f.depth[np.isfinite(f.depth)] for f in frames])
    raw = EXPECTED["depth"][EXPECTED["depth"] > 0] * float(EXPECTED["depth_units"])
    assert valid.size > 0.5 * EXPECTED["color"][..., 0].size
    assert raw.min() - 0.01 < valid.min() and valid.max() < raw.max() + 0.01


def test_reading_leaves_the_file_and_its_folder_untouched() -> None:
    before = hashlib.sha256(FIXTURE.read_bytes()).hexdigest(), sorted(os.listdir(FIXTURE.parent))
    read_all(FIXTURE)
    after = hashlib.sha256(FIXTURE.read_bytes()).hexdigest(), sorted(os.listdir(FIXTURE.parent))
    assert before == after


def test_extrinsics_from_tf_static_and_intrinsics_from_camera_info_messages(
    tmp_path: Path,
) -> None:
    """The variant without the text topics: /tf_static and sensor_msgs/CameraInfo only."""
    path = edited_copy(
        tmp_path / "variant.db3",
        "DELETE FROM messages WHERE topic_id IN (SELECT id FROM topics WHERE name LIKE '%/tf/ref_%'"
        " OR name LIKE '%_0/camera_info')",
    )
    info = open_librealsense_ros2(path).info
    reference = open_librealsense_ros2(FIXTURE).info
    # /tf_static keeps the float32 calibration in float64: closer to the truth than the text.
    np.testing.assert_allclose(
        info.depth_to_color.rotation, EXPECTED["built_rotation"], rtol=0, atol=1e-7
    )
    np.testing.assert_allclose(
        info.depth_to_color.translation, EXPECTED["built_translation"], rtol=0, atol=1e-8
    )
    # sensor_msgs/CameraInfo loses the model (2.59 writes plumb_bob) but not the numbers.
    color = reference.color.intrinsics
    assert info.color.intrinsics == Intrinsics(
        color.width,
        color.height,
        color.fx,
        color.fy,
        color.cx,
        color.cy,
        "brown_conrady",
        color.coeffs,
    )
    assert info.depth.intrinsics.matrix.tolist() == reference.depth.intrinsics.matrix.tolist()


def test_raw_images_and_header_stamps_without_metadata(tmp_path: Path) -> None:
    """The raw ``image/data`` variant; without metadata the header stamps are the times."""
    path = edited_copy(tmp_path / "raw.db3")
    with sqlite3.connect(path) as db:
        for name in ("Color", "Depth"):
            (old_id,) = db.execute(
                "SELECT id FROM topics WHERE name LIKE ? AND name LIKE '%image/data/%'",
                (f"%/{name}_0/%",),
            ).fetchone()
            prefix = f"/device_0/sensor_{0 if name == 'Depth' else 1}/{name}_0"
            new_id = db.execute(
                "INSERT INTO topics(name, type, serialization_format, offered_qos_profiles) "
                "VALUES (?, 'sensor_msgs/msg/Image', 'cdr', '')",
                (f"{prefix}/image/data",),
            ).lastrowid
            for row_id, data in db.execute(
                "SELECT id, data FROM messages WHERE topic_id = ?", (old_id,)
            ).fetchall():
                msg = TYPES.deserialize_cdr(data, "sensor_msgs/msg/CompressedImage")
                image = decode_compressed(msg.format, msg.data)
                raw = TYPES.types["sensor_msgs/msg/Image"](
                    header=msg.header,
                    height=image.shape[0],
                    width=image.shape[1],
                    encoding="rgb8" if image.ndim == 3 else "16UC1",
                    is_bigendian=0,
                    step=image.strides[0],
                    data=image.reshape(-1).view(np.uint8),
                )
                db.execute(
                    "UPDATE messages SET topic_id = ?, data = ? WHERE id = ?",
                    (new_id, bytes(TYPES.serialize_cdr(raw, "sensor_msgs/msg/Image")), row_id),
                )
        db.execute(
            "DELETE FROM messages WHERE topic_id IN "
            "(SELECT id FROM topics WHERE name LIKE '%image/metadata')"
        )
        stamps = {
            name: [
                t * 1e-9
                for (t,) in db.execute(
                    "SELECT timestamp FROM messages WHERE topic_id = (SELECT id FROM topics WHERE "
                    "name = ?) ORDER BY timestamp",
                    (f"/device_0/sensor_{s}/{name}_0/image/data",),
                )
            ]
            for name, s in (("Color", 1), ("Depth", 0))
        }
    source = open_librealsense_ros2(path)
    assert source.info.color.topic.endswith("Color_0/image/data")
    colors, depths = list(source.color_images()), list(source.depth_images())
    np.testing.assert_array_equal(np.stack([c.image for c in colors]), EXPECTED["color"])
    np.testing.assert_array_equal(np.stack([d.image for d in depths]), EXPECTED["depth"])
    assert [c.timestamp for c in colors] == stamps["Color"]
    assert [d.timestamp for d in depths] == stamps["Depth"]


def scene(frames: int = 4) -> tuple[SourceInfo, list[tuple[StampedImage, StampedImage]]]:
    """Distinct color and depth cameras, a rotated baseline, random pixels: (info, frames)."""
    color = Intrinsics(
        60, 44, 55.1, 54.7, 30.2, 21.4, "kannala_brandt4", (0.12, -0.03, 0.004, -0.0007, 0.0)
    )
    depth = Intrinsics(
        44, 34, 40.6, 40.2, 21.9, 16.3, "brown_conrady", (0.01, 0.002, 0.0, 0.0, 0.0)
    )
    depth_to_color = Extrinsics(
        rotation_from_quaternion(-0.006, 0.009, 0.001, 1.0), [0.0251, -0.0013, 0.0042]
    )
    return random_content(
        color,
        depth,
        depth_to_color,
        frames=frames,
        fps=15.0,
        start=3.25,
        depth_units=0.001,
        serial="777",
        seed=11,
        color_lag=0.002,
    )


def test_writer_round_trip_through_our_reader(tmp_path: Path) -> None:
    info, pairs = scene()
    path = tmp_path / "recording.db3"
    write_librealsense_ros2(path, RecordingContent(info, iter(pairs)))
    assert os.listdir(tmp_path) == ["recording.db3"]
    with sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True) as db:
        tables = {name for (name,) in db.execute("SELECT name FROM sqlite_master")}
    assert tables == {"topics", "messages", "timestamp_idx"}

    source = open_recording(path).source
    got = source.info
    assert got.format == "librealsense-ros2"
    assert got.color.intrinsics == as_float32(info.color.intrinsics)
    assert got.depth.intrinsics == as_float32(info.depth.intrinsics)
    # Text with 9 significant digits: float32 precision.
    np.testing.assert_allclose(
        got.depth_to_color.rotation, info.depth_to_color.rotation, rtol=0, atol=1e-8
    )
    np.testing.assert_allclose(
        got.depth_to_color.translation, info.depth_to_color.translation, rtol=0, atol=1e-10
    )
    assert got.depth_units == info.depth_units
    assert (got.color.count, got.depth.count, got.color.fps) == (4, 4, 15.0)
    assert got.device["Serial Number"] == "777"
    colors, depths = list(source.color_images()), list(source.depth_images())
    for (color, depth), got_color, got_depth in zip(pairs, colors, depths, strict=True):
        np.testing.assert_array_equal(got_color.image, color.image)
        np.testing.assert_array_equal(got_depth.image, depth.image)
        assert abs(got_color.timestamp - color.timestamp) < 1e-9
        assert abs(got_depth.timestamp - depth.timestamp) < 1e-9


def test_librealsense_2_59_plays_back_our_db3(tmp_path: Path) -> None:
    info, pairs = scene()
    path = tmp_path / "ours.db3"
    write_librealsense_ros2(path, RecordingContent(info, iter(pairs)))
    if not RS259_PYTHON.is_file():
        pytest.fail(f"{RS259_PYTHON} is missing: run `make setup` to install pyrealsense2")
    out = tmp_path / "played.npz"
    subprocess.run(
        [str(RS259_PYTHON), str(PLAYBACK), str(path), str(out)],
        check=True,
        timeout=300,
        capture_output=True,
    )
    played = np.load(out)

    np.testing.assert_array_equal(played["color"], np.stack([c.image for c, _ in pairs]))
    np.testing.assert_array_equal(played["depth"], np.stack([d.image for _, d in pairs]))
    np.testing.assert_allclose(
        played["color_timestamps"], [c.timestamp for c, _ in pairs], rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(
        played["depth_timestamps"], [d.timestamp for _, d in pairs], rtol=0, atol=1e-9
    )
    assert played_intrinsics(played, "color") == as_float32(info.color.intrinsics)
    assert played_intrinsics(played, "depth") == as_float32(info.depth.intrinsics)
    assert played["depth_units"] == np.float32(info.depth_units)
    np.testing.assert_allclose(played["rotation"], info.depth_to_color.rotation, rtol=0, atol=1e-6)
    np.testing.assert_allclose(
        played["translation"], info.depth_to_color.translation, rtol=0, atol=1e-7
    )
    assert (played["color_fps"], played["depth_fps"]) == (15, 15)


def copy_data(src_topic: str, dst_topic: str) -> str:
    """SQL giving the messages of ``dst_topic`` the (first) message data of ``src_topic``."""
    return (
        "UPDATE messages SET data = (SELECT data FROM messages WHERE topic_id = (SELECT id FROM "
        f"topics WHERE name = '{src_topic}')) WHERE topic_id = (SELECT id FROM topics WHERE "
        f"name = '{dst_topic}')"
    )


DEPTH, COLOR = "/device_0/sensor_0/Depth_0", "/device_0/sensor_1/Color_0"


@pytest.mark.parametrize(
    ("statements", "problem"),
    [
        (["DELETE FROM topics WHERE name LIKE '%Depth_0/image/data%'"], "no depth stream"),
        (["DELETE FROM topics WHERE name LIKE '%Color_0/image/data%'"], "no color stream"),
        ([copy_data(f"{COLOR}/info", f"{DEPTH}/info")], "unsupported Depth encoding 'RGB8'"),
        ([copy_data(f"{DEPTH}/camera_info", f"{COLOR}/camera_info")], "camera_info says"),
        (
            [
                "UPDATE messages SET data = substr(data, 1, 40) WHERE topic_id = "
                f"(SELECT id FROM topics WHERE name = '{COLOR}/image/data/compressed')"
            ],
            "bad Color frame",
        ),
    ],
)
def test_bad_content_raises_recording_error(
    tmp_path: Path, statements: list[str], problem: str
) -> None:
    path = edited_copy(tmp_path / "bad.db3", *statements)
    with pytest.raises(RecordingError, match=problem) as caught:
        read_all(path)
    assert str(caught.value).startswith(str(path))


def test_absurd_dimensions_raise_recording_error(tmp_path: Path) -> None:
    text = "width=100000;height=48;fx=1;ppx=1;fy=1;ppy=1;model=None;coeffs=0,0,0,0,0"
    data = bytes(
        TYPES.serialize_cdr(TYPES.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String")
    )
    path = edited_copy(tmp_path / "absurd.db3")
    with sqlite3.connect(path) as db:
        db.execute(
            "UPDATE messages SET data = ? WHERE topic_id = (SELECT id FROM topics WHERE "
            "name = '/device_0/sensor_1/Color_0/camera_info')",
            (data,),
        )
    with pytest.raises(RecordingError, match="absurd image size 100000x48"):
        read_all(path)


def test_truncated_and_fuzzed_copies_raise_nothing_but_recording_error(tmp_path: Path) -> None:
    data = FIXTURE.read_bytes()
    (truncated := tmp_path / "truncated.db3").write_bytes(data[: len(data) // 3])
    with pytest.raises(RecordingError, match=re.escape(str(truncated))):
        read_all(truncated)
    rng = np.random.default_rng(20259)
    outcomes = {"read": 0, "rejected": 0}
    for trial in range(240):
        path = tmp_path / f"fuzz{trial}.db3"
        if trial % 3 == 0:
            variant = data[: int(rng.integers(0, len(data)))]
        else:
            flipped = bytearray(data)
            for position in rng.integers(0, len(data), size=int(rng.integers(1, 4))):
                flipped[position] ^= 1 << int(rng.integers(0, 8))
            variant = bytes(flipped)
        path.write_bytes(variant)
        try:
            read_all(path)
            outcomes["read"] += 1
        except RecordingError as err:
            assert f"fuzz{trial}.db3" in str(err) and "\n" not in str(err)
            outcomes["rejected"] += 1
        path.unlink()
    assert outcomes["read"] > 0 and outcomes["rejected"] >= 80
