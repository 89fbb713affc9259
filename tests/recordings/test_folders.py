"""TUM RGB-D and Open3D/Redwood image folders: round trips, dataset layouts, bad input."""

from __future__ import annotations

import json
import logging
from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest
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
from lightest.recordings.folders import quantize_depth, write_folder

if TYPE_CHECKING:
    from pathlib import Path

COLOR = Intrinsics(64, 48, 60.0, 61.0, 31.5, 23.75, "brown_conrady", (0.05, -0.01, 0.0, 0.0, 0.0))
STAMPS = [1305031102.175304, 1305031102.211214, 1305031102.243211, 1305031102.275326]


def _content(
    rng: np.random.Generator,
    *,
    units: float,
    depth: Intrinsics = COLOR,
    depth_to_color: Extrinsics | None = None,
) -> tuple[RecordingContent, list[np.ndarray], list[np.ndarray]]:
    colors = [rng.integers(0, 256, (COLOR.height, COLOR.width, 3), np.uint8) for _ in STAMPS]
    depths = [rng.integers(0, 13000, (depth.height, depth.width), np.uint16) for _ in STAMPS]
    for image in depths:
        image[:3] = 0  # invalid rows survive as invalid
    info = SourceInfo(
        format="synth",
        color=StreamInfo("color", "rgb8", COLOR, len(STAMPS), 30.0),
        depth=StreamInfo("depth", "z16", depth, len(STAMPS), 30.0),
        depth_to_color=depth_to_color or Extrinsics(),
        depth_units=units,
    )
    pairs = [
        (StampedImage(t, c), StampedImage(t + 0.001, d))
        for t, c, d in zip(STAMPS, colors, depths, strict=True)
    ]
    return RecordingContent(info, iter(pairs)), colors, depths


@pytest.mark.parametrize(("layout", "units"), [("tum", 1 / 5000), ("redwood", 0.001)])
def test_registered_content_round_trips_exactly(tmp_path: Path, layout: str, units: float) -> None:
    content, colors, depths = _content(np.random.default_rng(1), units=units)
    path = tmp_path / layout
    write_folder(path, content, layout=layout)
    assert detect_format(path) == layout
    with open_recording(path) as recording:
        info = recording.info
        assert info.format == layout
        assert info.color.intrinsics == info.depth.intrinsics == COLOR
        assert info.depth_registered and info.depth_to_color.is_identity
        assert info.depth_units == units
        assert len(recording) == info.depth.count == 4
        got_colors = list(recording.source.color_images())
        got_depths = list(recording.source.depth_images())
        assert [c.timestamp for c in got_colors] == STAMPS
        # Redwood pairs by index and keeps one time per frame; TUM keeps both streams'.
        depth_stamps = [t + 0.001 for t in STAMPS] if layout == "tum" else STAMPS
        assert [d.timestamp for d in got_depths] == depth_stamps
        for color, depth, got_color, got_depth in zip(
            colors, depths, got_colors, got_depths, strict=True
        ):
            np.testing.assert_array_equal(got_color.image, color)
            np.testing.assert_array_equal(got_depth.image, depth)
        frames = list(recording.frames())
        expected = depths[2].astype(np.float32) * np.float32(units)
        expected[expected == 0] = np.nan
        np.testing.assert_array_equal(frames[2].depth, expected)
        # Color only: the same frames, no depth decoded.
        color_only = list(recording.frames(depth=False))
        assert [f.index for f in color_only] == [f.index for f in frames]
        assert all(np.isnan(f.depth).all() for f in color_only)
        np.testing.assert_array_equal(color_only[2].color, frames[2].color)


def test_tum_files_follow_the_dataset_format(tmp_path: Path) -> None:
    content, _, _ = _content(np.random.default_rng(2), units=1 / 5000)
    path = tmp_path / "recording_tum"
    write_recording(path, content, fmt="folder")
    lines = (path / "rgb.txt").read_text().splitlines()
    assert lines[0].startswith("#")
    entries = [line.split() for line in lines if not line.startswith("#")]
    assert entries[0] == ["1305031102.175304", "rgb/1305031102.175304.png"]
    assert len(entries) == 4
    depth_png = cv2.imread(str(path / "depth" / "1305031102.176304.png"), cv2.IMREAD_UNCHANGED)
    assert depth_png.dtype == np.uint16 and depth_png.shape == (48, 64)
    calibration = json.loads((path / "intrinsics.json").read_text())
    assert calibration["intrinsic_matrix"] == [60.0, 0.0, 0.0, 0.0, 61.0, 0.0, 31.5, 23.75, 1.0]


def test_writer_registers_depth_into_the_color_camera(tmp_path: Path) -> None:
    depth = Intrinsics(40, 30, 40.0, 40.0, 19.5, 14.5)
    extrinsics = Extrinsics(Rotation.from_euler("y", 0.03).as_matrix(), [0.025, 0.0, 0.001])
    content, _, depths = _content(
        np.random.default_rng(3), units=0.001, depth=depth, depth_to_color=extrinsics
    )
    path = tmp_path / "redwood"
    write_folder(path, content, layout="redwood")
    registration = DepthRegistration(depth, COLOR, extrinsics, depth_units=0.001)
    with open_recording(path) as recording:
        assert recording.depth_intrinsics == COLOR
        got = list(recording.source.depth_images())
    for raw, image in zip(depths, got, strict=True):
        expected = quantize_depth(registration(raw), 0.001)
        assert image.image.shape == (COLOR.height, COLOR.width)
        np.testing.assert_array_equal(image.image, expected)
        assert 0.3 < np.count_nonzero(expected) / expected.size < 1.0


def test_writing_replaces_a_folder_and_a_failed_write_keeps_it(tmp_path: Path) -> None:
    path = tmp_path / "tum"
    content, colors, _ = _content(np.random.default_rng(4), units=1 / 5000)
    write_folder(path, content, layout="tum")
    content, colors, _ = _content(np.random.default_rng(5), units=1 / 5000)
    write_folder(path, content, layout="tum")
    first = next(open_recording(path).source.color_images())
    np.testing.assert_array_equal(first.image, colors[0])
    bad, _, _ = _content(
        np.random.default_rng(6), units=1 / 5000, depth=Intrinsics(8, 8, 8, 8, 4, 4)
    )
    bad_pairs = [(c, StampedImage(d.timestamp, d.image[:4])) for c, d in bad.frames]
    with pytest.raises(ValueError, match="does not match"):
        write_folder(path, RecordingContent(bad.info, bad_pairs), layout="tum")
    np.testing.assert_array_equal(next(open_recording(path).source.color_images()).image, colors[0])
    assert [p.name for p in tmp_path.iterdir()] == ["tum"]


def _tum_dataset(path: Path, rng: np.random.Generator, size: tuple[int, int] = (480, 640)) -> None:
    """A folder as the TUM RGB-D downloads are: PNGs named by time, listings with a header."""
    (path / "rgb").mkdir(parents=True)
    (path / "depth").mkdir()
    header = "# color images\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n"
    rgb, depth = [header], [header.replace("color", "depth")]
    for i, t in enumerate(STAMPS[:2]):
        color = rng.integers(0, 256, (*size, 3), np.uint8)
        cv2.imwrite(str(path / "rgb" / f"{t:.6f}.png"), color)
        dt = t + 0.015
        cv2.imwrite(str(path / "depth" / f"{dt:.6f}.png"), np.full(size, 5000 * (i + 1), np.uint16))
        rgb.append(f"{t:.6f} rgb/{t:.6f}.png\n")
        depth.append(f"{dt:.6f} depth/{dt:.6f}.png\n")
    (path / "rgb.txt").write_text("".join(rgb))
    (path / "depth.txt").write_text("".join(depth))


def test_tum_dataset_without_calibration_uses_the_default(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    _tum_dataset(tmp_path, np.random.default_rng(7))
    with caplog.at_level(logging.WARNING, logger="lightest.recordings.folders"):
        recording = open_recording(tmp_path)
    assert "no intrinsics file" in caplog.text
    assert recording.color_intrinsics == Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    assert recording.info.depth_units == 1 / 5000
    frames = list(recording.frames())
    assert [f.timestamp for f in frames] == STAMPS[:2]
    # 5000 units per metre: 1 m, then 2 m.
    assert float(frames[0].depth[100, 100]) == pytest.approx(1.0)
    assert float(frames[1].depth[100, 100]) == pytest.approx(2.0)


def test_tum_camera_json_sets_the_calibration(tmp_path: Path) -> None:
    _tum_dataset(tmp_path, np.random.default_rng(8))
    matrix = [517.3, 0, 0, 0, 516.5, 0, 318.6, 255.3, 1]  # Open3D: column-major
    (tmp_path / "camera.json").write_text(
        json.dumps({"width": 640, "height": 480, "intrinsic_matrix": matrix})
    )
    intrinsics = open_recording(tmp_path).color_intrinsics
    assert (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy) == (
        517.3,
        516.5,
        318.6,
        255.3,
    )


def test_redwood_jpeg_folder_with_open3d_intrinsics(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    (tmp_path / "color").mkdir()
    (tmp_path / "depth").mkdir()
    for i in (0, 1, 2, 10):  # natural order: 10 comes last
        color = rng.integers(0, 256, (48, 64, 3), np.uint8)
        cv2.imwrite(str(tmp_path / "color" / f"{i}.jpg"), color)
        cv2.imwrite(str(tmp_path / "depth" / f"{i}.png"), np.full((48, 64), 1000 + i, np.uint16))
    matrix = [60.0, 0, 0, 0, 61.0, 0, 31.5, 23.5, 1]
    (tmp_path / "camera_intrinsic.json").write_text(
        json.dumps({"width": 64, "height": 48, "intrinsic_matrix": matrix})
    )
    with open_recording(tmp_path) as recording:
        assert recording.format == "redwood"
        assert recording.info.color.encoding == "jpeg"
        assert recording.color_intrinsics == Intrinsics(64, 48, 60.0, 61.0, 31.5, 23.5)
        assert recording.fps == 30.0
        frames = list(recording.frames())
    assert [f.timestamp for f in frames] == [0.0, 1 / 30, 2 / 30, 3 / 30]
    assert [float(f.depth[0, 0]) for f in frames] == pytest.approx([1.0, 1.001, 1.002, 1.010])
    decoded = cv2.imread(str(tmp_path / "color" / "10.jpg"))[..., ::-1]
    np.testing.assert_array_equal(frames[3].color, decoded)


def _write_png(path: Path, image: np.ndarray) -> None:
    assert cv2.imwrite(str(path), image)


@pytest.mark.parametrize(
    ("breakage", "culprit", "message"),
    [
        ("missing_file", "rgb.txt", r"line 5: rgb/1305031102.211214.png does not exist"),
        ("garbage_png", "depth/1305031102.190304.png", "not a readable PNG or JPEG image"),
        ("depth_size", "depth/1305031102.190304.png", "depth is 32x24 but color is 640x480"),
        ("depth_8bit", "depth/1305031102.190304.png", "depth image is uint8 x 1, expected 16-bit"),
        ("bad_line", "depth.txt", r"line 6 is not 'timestamp filename': 'oops'"),
        ("empty_listing", "rgb.txt", "lists no images"),
        ("bad_json", "intrinsics.json", "is not a PinholeCameraIntrinsic JSON"),
        ("json_size", "intrinsics.json", "is for 320x240 images, the recording's are 640x480"),
    ],
)
def test_bad_tum_folders(tmp_path: Path, breakage: str, culprit: str, message: str) -> None:
    _tum_dataset(tmp_path, np.random.default_rng(10))
    first_depth = tmp_path / "depth" / "1305031102.190304.png"
    if breakage == "missing_file":
        (tmp_path / "rgb" / "1305031102.211214.png").unlink()
    elif breakage == "garbage_png":
        first_depth.write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    elif breakage == "depth_size":
        _write_png(first_depth, np.ones((24, 32), np.uint16))
    elif breakage == "depth_8bit":
        _write_png(first_depth, np.ones((480, 640), np.uint8))
    elif breakage == "bad_line":
        with (tmp_path / "depth.txt").open("a") as listing:
            listing.write("oops\n")
    elif breakage == "empty_listing":
        (tmp_path / "rgb.txt").write_text("# nothing\n")
    elif breakage == "bad_json":
        (tmp_path / "intrinsics.json").write_text('{"width": 640')
    elif breakage == "json_size":
        matrix = [300.0, 0, 0, 0, 300.0, 0, 160, 120, 1]
        (tmp_path / "intrinsics.json").write_text(
            json.dumps({"width": 320, "height": 240, "intrinsic_matrix": matrix})
        )
    with pytest.raises(RecordingError, match=message) as error:
        open_recording(tmp_path)
    assert error.value.path == tmp_path / culprit


def test_bad_redwood_folders(tmp_path: Path) -> None:
    (tmp_path / "color").mkdir()
    (tmp_path / "depth").mkdir()
    with pytest.raises(RecordingError, match=r"has no \.png/\.jpg/\.jpeg images") as error:
        open_recording(tmp_path)
    assert error.value.path == tmp_path / "color"
    for i in range(2):
        _write_png(tmp_path / "color" / f"{i:06d}.png", np.zeros((48, 64, 3), np.uint8))
    _write_png(tmp_path / "depth" / "000000.png", np.zeros((48, 64), np.uint16))
    with pytest.raises(RecordingError, match="color/ has 2 images but depth/ has 1"):
        open_recording(tmp_path)
    _write_png(tmp_path / "depth" / "000001.png", np.zeros((48, 64), np.uint16))
    with pytest.raises(RecordingError, match="images are 64x48, not the 640x480"):
        open_recording(tmp_path)
    (tmp_path / "intrinsic.json").write_text(
        json.dumps({"width": 64, "height": 48, "intrinsic_matrix": [50, 0, 0, 0, 50, 0, 32, 24, 1]})
    )
    (tmp_path / "timestamps.txt").write_text("0.0\n")
    with pytest.raises(RecordingError, match="has 1 timestamps for 2 frames"):
        open_recording(tmp_path)
    (tmp_path / "timestamps.txt").write_text("# s\n0.5\n0.55\n")
    recording = open_recording(tmp_path)
    assert [f.timestamp for f in recording.frames()] == [0.5, 0.55]
    assert recording.fps == 20.0
