"""The command line as a user meets it: help, and bad input as one line with exit code 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


def _lightest(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "lightest", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_subcommands() -> None:
    result = _lightest("--help")
    assert result.returncode == 0
    assert "info" in result.stdout


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda tmp: tmp / "missing.bag", "no such file or directory"),
        (lambda tmp: _write(tmp / "notes.bag", b"hello, not a bag"), "not a recording"),
        (lambda tmp: _write(tmp / "empty.db3", b""), "not a recording"),
        (lambda tmp: _write(tmp / "trunc.bag", b"#ROSBAG V2.0\n\x04\x00"), "bag"),
        (lambda tmp: (tmp / "folder").mkdir() or tmp / "folder", "folder is not a recording"),
        (lambda tmp: tmp / ("r" * 300), "cannot be looked up (File name too long)"),
    ],
)
def test_bad_recording_is_one_line_exit_2(tmp_path: Path, make, problem: str) -> None:
    path = make(tmp_path)
    before = path.read_bytes() if os.path.isfile(path) else None  # False on a name too long
    result = _lightest("info", str(path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(path) in lines[0]
    assert problem in lines[0]
    assert "Traceback" not in result.stderr
    if before is not None:
        assert path.read_bytes() == before


@pytest.mark.parametrize(
    ("args", "problem"),
    [
        (("estimate", "recordings/default"), "--out"),
        (("estimate", "x.db3", "--out", "y", "--budget", "two"), "--budget"),
        (("frobnicate",), "frobnicate"),
        # Zenoh raised these as tracebacks once the set-up was done (lightest.fuzz found them).
        (("serve", "x.db3", "--stream", "a/b"), "--stream"),
        (("serve", "x.db3", "--listen", "udp/"), "--listen"),
        (("composite", "--objects", "s.json", "--out", "o", "--stream", "$*"), "--stream"),
        (("composite", "--objects", "s.json", "--out", "o", "--connect", "junk"), "--connect"),
        # NaN and infinities passed the range checks (lightest.fuzz: a render of NaN exposure
        # exited 0, a composite of one waited for a stream).
        (("render", "x.db3", "--objects", "s", "--out", "o", "--exposure", "nan"), "--exposure"),
        (("composite", "--objects", "s", "--out", "o", "--exposure=-1"), "--exposure"),
        (("serve", "x.db3", "--wait-subscriber", "nan"), "--wait-subscriber"),
        (("sun", "x.db3", "--out", "o", "--lat", "91"), "--lat"),
        (("ratio", "x.db3", "--out", "o", "--eps-r", "inf"), "--eps-r"),
        (("synth", "--out", "o", "--exposure-jitter", "inf"), "--exposure-jitter"),
        (("synth", "--out", "o", "--light-radius=-1"), "--light-radius"),
        (("synth", "--out", "o", "--scale", "1e308"), "--scale"),
        (("synth", "--out", "o", "--scale", "1e-320"), "--scale"),
        (("synth", "--out", "o", "--seed=-1"), "--seed"),
    ],
)
def test_argument_errors_are_one_line_exit_2(args: tuple[str, ...], problem: str) -> None:
    result = _lightest(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert problem in lines[0] and "--help" in lines[0]


def test_reference_frames_that_leave_no_frame_are_an_error(tmp_path: Path) -> None:
    recording = Path(__file__).resolve().parents[1] / "recordings" / "default" / "recording.db3"
    out = tmp_path / "lights.jsonl"
    result = _lightest(
        "estimate", str(recording), "--reference-frames", "0:1000", "--out", str(out)
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "32 frames" in lines[0] and "no frame" in lines[0]
    assert not out.exists()


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def test_info_json_reads_a_librealsense_recording() -> None:
    fixture = Path(__file__).parent / "fixtures" / "librealsense"
    result = _lightest("info", "--json", str(fixture / "rs259.db3"))
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    # What pyrealsense2 2.59 recorded (tools/realsense/record.py wrote it to the .npz).
    expected = np.load(fixture / "rs259.npz")
    assert info["format"] == "librealsense-ros2"
    assert info["frames"] == len(expected["color"])
    assert info["fps"] == pytest.approx(float(expected["played_color_fps"]))
    assert info["duration_s"] == pytest.approx(info["frames"] / info["fps"])
    assert info["depth_units"] == pytest.approx(float(expected["depth_units"]))
    for name in ("color", "depth"):
        camera = info[name]
        assert [camera["width"], camera["height"]] == expected[f"played_{name}_size"].tolist()
        fx, fy, cx, cy = expected[f"played_{name}_k"]
        assert (camera["fx"], camera["fy"], camera["cx"], camera["cy"]) == pytest.approx(
            (fx, fy, cx, cy)
        )
        assert camera["distortion"]["coeffs"] == pytest.approx(
            expected[f"played_{name}_coeffs"].tolist()
        )
    np.testing.assert_allclose(
        info["depth_to_color"]["rotation"], expected["played_rotation"], atol=1e-6
    )
    np.testing.assert_allclose(
        info["depth_to_color"]["translation"], expected["played_translation"], atol=1e-6
    )


THREADS = """
import json, os, sys
import cv2
from threadpoolctl import threadpool_info
import lightest.cli, lightest.pipeline.estimator
names = ("OPENBLAS_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")
imported = {name: os.environ.get(name) for name in names}
lightest.cli.main(["info", sys.argv[1]])
blas = sorted({i["num_threads"] for i in threadpool_info() if i["internal_api"] == "openblas"})
after = {name: os.environ.get(name) for name in names}
print(json.dumps({"imported": imported, "after": after, "blas": blas, "cv2": cv2.getNumThreads()}))
"""


@pytest.mark.parametrize(("given", "threads"), [(None, 1), ("2", 2)])
def test_the_command_line_limits_threads_not_the_import(given: str | None, threads: int) -> None:
    """Importing lightest leaves the environment alone; ``main`` gives OpenBLAS and OpenCV one
    worker thread each (and says so to child processes), unless the environment names a number.
    """
    names = ("OPENBLAS_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")
    env = {k: v for k, v in os.environ.items() if k not in names}
    if given is not None:
        env |= dict.fromkeys(names, given)
    fixture = Path(__file__).parent / "fixtures" / "librealsense" / "rs259.db3"
    result = subprocess.run(
        [sys.executable, "-c", THREADS, str(fixture)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report["imported"] == dict.fromkeys(names, given)
    assert report["after"] == dict.fromkeys(names, given or "1")
    assert report["blas"] == [threads]
    assert report["cv2"] == threads


@pytest.mark.parametrize("day", ["2026-06-21", "2026/06/21", "21.06.2026", "June 21, 2026"])
def test_sun_takes_vectors_and_days_as_typed(tmp_path: Path, day: str) -> None:
    # Parsed, the command reaches the recording, which is missing: its error, not argparse's.
    missing = tmp_path / "missing.bag"
    vectors = ("--north", "-0.34,0.70,-0.63", "--up", "-0,-1,0")
    where = ("--lat", "48.1", "--lon", "-1.7", "--date", day)
    result = _lightest("sun", str(missing), "--out", str(tmp_path / "sun.jsonl"), *where, *vectors)
    assert result.returncode == 2
    assert "no such file or directory" in result.stderr and "--help" not in result.stderr


def test_sun_refuses_a_day_whose_month_is_unclear(tmp_path: Path) -> None:
    result = _lightest("sun", "x.bag", "--out", str(tmp_path / "s.jsonl"), "--date", "01/02/2026")
    assert result.returncode == 2
    assert "--date" in result.stderr and "2026-06-21" in result.stderr


@pytest.mark.parametrize(
    ("option", "value"),
    [("--lights", "99999999999999999999"), ("--occluders", "9")],
)
def test_synth_says_which_option_is_out_of_range(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    from lightest.cli import main

    assert main(["synth", "--out", str(tmp_path / "s"), f"{option}={value}"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"lightest synth: error: {option} must ")


def test_a_reference_the_system_cannot_look_up_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lightest.cli import main

    recording = Path(__file__).resolve().parents[1] / "recordings" / "default" / "recording.db3"
    args = ["ratio", str(recording), "--out", str(tmp_path / "r"), "--reference", "r" * 300]
    assert main(args) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("lightest ratio: error: --reference rrr")
    assert line.endswith("File name too long")


def test_a_zenoh_failure_is_one_line_naming_the_endpoints_and_config(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lightest.cli import main

    config = tmp_path / "bad.json5"
    config.write_text("{\n")  # zenoh's syntax error spans several lines
    args = ["serve", "x.db3", "--listen", "tcp/127.0.0.1:0", "--config", str(config)]
    assert main(args) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(
        f"lightest serve: error: zenoh (--listen tcp/127.0.0.1:0, --config {config}): "
    )
