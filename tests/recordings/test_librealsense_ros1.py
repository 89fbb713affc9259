"""librealsense ROS1 .bag: read what SDK 2.54 recorded, write what SDK 2.54 plays back."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from recording_content import played_intrinsics, random_content, read_all
from rosbags.rosbag1 import Reader, Writer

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
from lightest.recordings.librealsense_ros1 import open_librealsense_ros1, write_librealsense_ros1

if TYPE_CHECKING:
    from collections.abc import Callable

REPO = Path(__file__).resolve().parents[2]
FIXTURE = REPO / "tests/fixtures/librealsense/rs254.bag"
EXPECTED = np.load(FIXTURE.with_suffix(".npz"))
PLAYBACK = REPO / "tools/realsense/playback.py"
RS254_PYTHON = REPO / ".venv-rs254/bin/python"


def test_fixture_matches_what_librealsense_recorded() -> None:
    source = open_librealsense_ros1(FIXTURE)
    info = source.info
    colors, depths = list(source.color_images()), list(source.depth_images())
    source.close()

    assert info.format == "librealsense-ros1"
    np.testing.assert_array_equal(np.stack([c.image for c in colors]), EXPECTED["color"])
    np.testing.assert_array_equal(np.stack([d.image for d in depths]), EXPECTED["depth"])
    # Header stamps: librealsense converts ms to ROS time with ~100 ns of float error.
    np.testing.assert_allclose(
        [c.timestamp for c in colors], EXPECTED["color_timestamps"], rtol=0, atol=1e-6
    )
    np.testing.assert_allclose(
        [d.timestamp for d in depths], EXPECTED["depth_timestamps"], rtol=0, atol=1e-6
    )
    assert info.color.intrinsics == played_intrinsics(EXPECTED, "played_color")
    assert info.depth.intrinsics == played_intrinsics(EXPECTED, "played_depth")
    assert info.color.intrinsics.model == "inverse_brown_conrady"
    assert info.depth_units == float(EXPECTED["depth_units"])
    assert np.float32(info.depth_units) == np.float32(EXPECTED["played_depth_units"])
    # The file keeps the rotation as a quaternion computed from float32: ~1e-7 of the truth.
    for truth in ("built", "played"):
        np.testing.assert_allclose(
            info.depth_to_color.rotation, EXPECTED[f"{truth}_rotation"], rtol=0, atol=1e-7
        )
        np.testing.assert_allclose(
            info.depth_to_color.translation, EXPECTED[f"{truth}_translation"], rtol=0, atol=1e-8
        )
    assert (info.color.count, info.depth.count) == (5, 5)
    assert (info.color.fps, info.depth.fps) == (30.0, 30.0)
    assert info.device["Serial Number"] == "000000000001"
    assert not info.depth_registered


def test_open_recording_detects_and_registers() -> None:
    assert detect_format(FIXTURE) == "librealsense-ros1"
    with open_recording(FIXTURE) as recording:
        frames = list(recording.frames())
    assert [f.index for f in frames] == list(range(5))
    np.testing.assert_array_equal(np.stack([f.color for f in frames]), EXPECTED["color"])
    assert all(np.isfinite(f.depth).mean() > 0.5 for f in frames)
    # Registered depth keeps the metric range of the raw depth (0.5..1.6 m at 0.125 mm).
    valid = np.concatenate([f.depth[np.isfinite(f.depth)] for f in frames])
    raw = EXPECTED["depth"][EXPECTED["depth"] > 0] * float(EXPECTED["depth_units"])
    assert raw.min() - 0.01 < valid.min() and valid.max() < raw.max() + 0.01


def test_reading_leaves_the_file_and_its_folder_untouched() -> None:
    before = hashlib.sha256(FIXTURE.read_bytes()).hexdigest(), sorted(os.listdir(FIXTURE.parent))
    read_all(FIXTURE)
    after = hashlib.sha256(FIXTURE.read_bytes()).hexdigest(), sorted(os.listdir(FIXTURE.parent))
    assert before == after


def scene(frames: int = 4) -> tuple[SourceInfo, list[tuple[StampedImage, StampedImage]]]:
    """Distinct color and depth cameras, a rotated baseline, random pixels: (info, frames)."""
    color = Intrinsics(
        56, 42, 50.3, 50.9, 27.6, 20.8, "brown_conrady", (0.05, -0.11, 0.002, -0.001, 0.03)
    )
    depth = Intrinsics(40, 30, 36.1, 36.3, 19.7, 14.6, "none")
    depth_to_color = Extrinsics(
        rotation_from_quaternion(0.004, -0.012, 0.003, 1.0), [-0.0152, 0.0004, 0.0011]
    )
    return random_content(
        color,
        depth,
        depth_to_color,
        frames=frames,
        fps=30.0,
        start=12.5,
        depth_units=0.0001,
        serial="424242",
        seed=7,
        color_lag=0.004,
    )


def test_writer_round_trip_through_our_reader(tmp_path: Path) -> None:
    info, pairs = scene()
    path = tmp_path / "recording.bag"
    path.write_bytes(b"an older recording")
    write_librealsense_ros1(path, RecordingContent(info, iter(pairs)))
    assert os.listdir(tmp_path) == ["recording.bag"]

    source = open_recording(path).source
    got = source.info
    assert got.format == "librealsense-ros1"
    assert got.color.intrinsics == as_float32(info.color.intrinsics)
    assert got.depth.intrinsics == as_float32(info.depth.intrinsics)
    np.testing.assert_allclose(
        got.depth_to_color.rotation, info.depth_to_color.rotation, rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(
        got.depth_to_color.translation, info.depth_to_color.translation, rtol=0, atol=1e-12
    )
    assert got.depth_units == info.depth_units
    assert (got.color.count, got.depth.count, got.color.fps) == (4, 4, 30.0)
    assert got.device["Serial Number"] == "424242"
    colors, depths = list(source.color_images()), list(source.depth_images())
    for (color, depth), got_color, got_depth in zip(pairs, colors, depths, strict=True):
        np.testing.assert_array_equal(got_color.image, color.image)
        np.testing.assert_array_equal(got_depth.image, depth.image)
        assert abs(got_color.timestamp - color.timestamp) < 1e-9
        assert abs(got_depth.timestamp - depth.timestamp) < 1e-9


def play_back(python: Path, recording: Path, out: Path) -> np.lib.npyio.NpzFile:
    """What librealsense's playback (run by ``python``) reads from ``recording``."""
    if not python.is_file():
        pytest.fail(f"{python} is missing: run `make setup` to install pyrealsense2 for it")
    subprocess.run(
        [str(python), str(PLAYBACK), str(recording), str(out)],
        check=True,
        timeout=300,
        capture_output=True,
    )
    return np.load(out)


def test_librealsense_2_54_plays_back_our_bag(tmp_path: Path) -> None:
    info, pairs = scene()
    path = tmp_path / "ours.bag"
    write_librealsense_ros1(path, RecordingContent(info, iter(pairs)))
    played = play_back(RS254_PYTHON, path, tmp_path / "played.npz")

    np.testing.assert_array_equal(played["color"], np.stack([c.image for c, _ in pairs]))
    np.testing.assert_array_equal(played["depth"], np.stack([d.image for _, d in pairs]))
    np.testing.assert_allclose(
        played["color_timestamps"], [c.timestamp for c, _ in pairs], rtol=0, atol=1e-6
    )
    np.testing.assert_allclose(
        played["depth_timestamps"], [d.timestamp for _, d in pairs], rtol=0, atol=1e-6
    )
    assert played_intrinsics(played, "color") == as_float32(info.color.intrinsics)
    assert played_intrinsics(played, "depth") == as_float32(info.depth.intrinsics)
    assert played["depth_units"] == np.float32(info.depth_units)
    np.testing.assert_allclose(played["rotation"], info.depth_to_color.rotation, rtol=0, atol=1e-6)
    np.testing.assert_allclose(
        played["translation"], info.depth_to_color.translation, rtol=0, atol=1e-7
    )
    assert (played["color_fps"], played["depth_fps"]) == (30, 30)


def copy_bag(dst: Path, keep: Callable[[str], bool]) -> None:
    """The fixture bag with only the topics ``keep`` accepts, as librealsense wrote them."""
    with Reader(FIXTURE) as reader, Writer(dst) as writer:
        connections = {
            c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest)
            for c in reader.connections
            if keep(c.topic)
        }
        for connection, time_ns, raw in reader.messages():
            if connection.id in connections:
                writer.write(connections[connection.id], time_ns, raw)


def test_bag_without_depth_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "no_depth.bag"
    copy_bag(path, lambda topic: "/Depth_0/" not in topic)
    with pytest.raises(RecordingError, match="no depth stream"):
        open_librealsense_ros1(path)
    copy_bag(path := tmp_path / "copy.bag", lambda topic: True)
    assert len(read_all(path)[0]) == 5


def test_truncated_and_bit_flipped_copies_raise_recording_error(tmp_path: Path) -> None:
    data = FIXTURE.read_bytes()
    truncated = tmp_path / "truncated.bag"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError, match=re.escape(str(truncated))):
        read_all(truncated)
    # The first connection record's header length: the index cannot be parsed.
    flipped = bytearray(data)
    flipped[len(b"#ROSBAG V2.0\n") + 1] ^= 0x40
    (bad := tmp_path / "flipped.bag").write_bytes(bytes(flipped))
    with pytest.raises(RecordingError, match=re.escape(str(bad))):
        read_all(bad)


def test_fuzzed_copies_raise_nothing_but_recording_error(tmp_path: Path) -> None:
    """Truncations and bit flips of the SDK's bag (LZ4 chunks: mostly caught by checksums)
    and of our uncompressed one (flips reach the message parsers)."""
    info, pairs = scene(frames=2)
    ours = tmp_path / "ours.bag"
    write_librealsense_ros1(ours, RecordingContent(info, iter(pairs)))
    rng = np.random.default_rng(20254)
    path = tmp_path / "fuzz.bag"
    outcomes = {"read": 0, "rejected": 0}
    for data in (FIXTURE.read_bytes(), ours.read_bytes()):
        for trial in range(150):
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
                assert "fuzz.bag" in str(err) and "\n" not in str(err)
                outcomes["rejected"] += 1
    # Flips in pixel data still read; truncations and flips in the structure must not.
    assert outcomes["read"] > 0 and outcomes["rejected"] >= 100


def test_image_size_disagreeing_with_camera_info_is_rejected(tmp_path: Path) -> None:
    info, pairs = scene(frames=2)
    path = tmp_path / "ours.bag"
    write_librealsense_ros1(path, RecordingContent(info, iter(pairs)))
    bad = tmp_path / "mismatch.bag"
    shutil.copy(path, bad)
    data = bytearray(bad.read_bytes())
    # Rewrite the first color image's width field (56 -> 28: twice the rows of 28 columns).
    marker = np.uint32(42).tobytes() + np.uint32(56).tobytes() + np.uint32(4).tobytes() + b"rgb8"
    at = bytes(data).index(marker)
    data[at + 4 : at + 8] = np.uint32(28).tobytes()
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="camera_info says"):
        read_all(bad)
