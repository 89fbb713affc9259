"""``--rerun``: the run's log read back with rerun's own reader (``rerun.chunk.RrdReader``),
against the JSON lines of the same run and the scene set up from the same recording."""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
import rerun_cli
from rerun.chunk import RrdReader

from lightest.cli import main
from lightest.interfaces import LightEstimate
from lightest.pipeline import EstimatorConfig, LightEstimator, prepare_scene
from lightest.recordings import open_recording
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth
from lightest.viz import rerun as viz_rerun

#: Two lights over two occluders at half size: 3 reference frames, then 7 to estimate, the
#: first light moving in 3 and the second off in the middle of the last 3.
SCENE = PRESETS["default"].replace(
    scale=0.5,
    occluders=2,
    reference_frames=3,
    static_frames=1,
    move_frames=3,
    switch_frames=3,
    dim_frames=0,
)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("rerun")
    write_synth(root, generate_scene(SCENE, 4), fmt="db3", progress=False)
    return root


@pytest.fixture(scope="module")
def estimated(recording: Path) -> tuple[list[dict], dict[str, list[dict]], Path]:
    """The JSON lines and the rerun log of one ``lightest estimate --rerun`` run, and the
    folder they are in."""
    out = recording / "run"
    code = main(
        [
            "estimate",
            str(recording / "recording.db3"),
            *("--out", str(out / "lights.jsonl"), "--rerun", str(out / "run.rrd")),
            *("--cache", str(recording / "cache"), "--quiet"),
        ]
    )
    assert code == 0
    lines = [json.loads(text) for text in (out / "lights.jsonl").read_text().splitlines()]
    return lines, _entities(out / "run.rrd"), out


def _entities(path: Path) -> dict[str, list[dict[str, Any]]]:
    """The rows of each entity of the .rrd at ``path``: {"time": int ns or None (static),
    column: value}, in time order, the static ones first."""
    rows: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        assert set(chunk.timeline_names) <= {"time"}, "the recording's time the one timeline"
        names = [n for n in batch.schema.names if n not in ("rerun.controls.RowId", "time")]
        times = [None] * batch.num_rows
        if "time" in batch.schema.names:
            times = pc.cast(batch.column("time"), pa.int64()).to_pylist()
        columns = {name: batch.column(name).to_pylist() for name in names}
        for row, stamp in enumerate(times):
            rows[chunk.entity_path].append(
                {"time": stamp, **{name: values[row] for name, values in columns.items()}}
            )
    for entity in rows.values():
        entity.sort(key=lambda row: -1 if row["time"] is None else row["time"])
    return rows


def _ns(seconds: float) -> int:
    return round(seconds * 1e9)


def _timed(rows: list[dict], column: str) -> dict[int, Any]:
    """Time (ns) -> the value of ``column`` in the rows that have one."""
    return {row["time"]: row[column] for row in rows if row.get(column) is not None}


def test_the_scene_is_logged_once_as_set_up(recording: Path, estimated) -> None:
    _, entities, _ = estimated
    with open_recording(recording / "recording.db3") as source:
        scene = prepare_scene(source)
    geometry = scene.geometry
    plane = geometry.plane
    for path in ("/world", "/world/points", "/world/plane", "/world/occluders", "/world/camera"):
        assert [row["time"] for row in entities[path]] == [None], path
    (points,) = entities["/world/points"]
    known = np.all(np.isfinite(geometry.points), axis=2)
    np.testing.assert_array_equal(
        points["Points3D:positions"], geometry.points[known].astype(np.float32)
    )
    assert len(points["Points3D:colors"]) == known.sum()
    (quad,) = entities["/world/plane"]
    corners = np.array(quad["Mesh3D:vertex_positions"])
    assert corners.shape == (4, 3) and len(quad["Mesh3D:triangle_indices"]) == 2
    # On the plane, to the float32 rounding of metre-sized coordinates.
    assert np.abs(plane.signed_distance(corners)).max() < 1e-6
    # It covers every plane point.
    inside = plane.frame.inverse().apply(geometry.points[known & plane.inliers])[:, :2]
    local = plane.frame.inverse().apply(corners)[:, :2]
    assert (inside.min(axis=0) >= local.min(axis=0) - 1e-6).all()
    assert (inside.max(axis=0) <= local.max(axis=0) + 1e-6).all()
    (mesh,) = entities["/world/occluders"]
    vertices = np.array(mesh["Mesh3D:vertex_positions"])
    faces = np.array(mesh["Mesh3D:triangle_indices"])
    assert len(faces) > 0 and faces.min() >= 0 and faces.max() < len(vertices)
    normals = np.linalg.norm(mesh["Mesh3D:vertex_normals"], axis=1)
    np.testing.assert_allclose(normals[normals > 0], 1.0, atol=1e-6)
    (camera,) = entities["/world/camera"]
    intrinsics = geometry.intrinsics
    assert camera["Pinhole:resolution"] == [[intrinsics.width, intrinsics.height]]
    # Column-major; rerun's pixel centres are half a pixel off lightest's.
    (matrix,) = camera["Pinhole:image_from_camera"]
    expected = intrinsics.matrix + np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]])
    assert matrix == np.float32(expected.T.ravel()).tolist()


def test_each_frame_is_logged_at_its_timestamp(estimated) -> None:
    lines, entities, out = estimated
    stamps = [_ns(line["timestamp"]) for line in lines]
    assert len(lines) == SCENE.frame_count - SCENE.reference_frames
    for path in ("/world/camera/image", "/ratio", "/intensity/ambient"):
        assert [row["time"] for row in entities[path] if row["time"] is not None] == stamps, path
    shapes = {"/world/camera/image": (240, 320, 3), "/ratio": (120, 160, 3)}
    media = {"/world/camera/image": ["image/jpeg"], "/ratio": ["image/png"]}
    for path, shape in shapes.items():
        for row in entities[path]:
            assert row["EncodedImage:media_type"] == media[path]
            (blob,) = row["EncodedImage:blob"]
            assert cv2.imdecode(np.array(blob, dtype=np.uint8), cv2.IMREAD_COLOR).shape == shape
    ambient = _timed(entities["/intensity/ambient"], "Scalars:scalars")
    assert [ambient[stamp] for stamp in stamps] == [[line["ambient"]] for line in lines]
    for line, stamp in zip(lines, stamps, strict=True):
        for stage, ms in line["timing_ms"].items():
            # The lines round the timings to the microsecond.
            (logged,) = _timed(entities[f"/timing_ms/{stage}"], "Scalars:scalars")[stamp]
            assert abs(logged - ms) <= 5e-4 + 1e-9
    # The run's outputs and nothing else: no temporary left.
    assert sorted(p.name for p in out.iterdir()) == ["lights.jsonl", "run.rrd"]


def test_a_lights_positions_over_time_are_the_lines(estimated) -> None:
    lines, entities, _ = estimated
    ids = sorted({light["id"] for line in lines for light in line["lights"]})
    assert ids, "the run found lights"
    centre = None
    for light_id in ids:
        found = {
            _ns(line["timestamp"]): light
            for line in lines
            for light in line["lights"]
            if light["id"] == light_id
        }
        rows = entities[f"/world/lights/{light_id}"]
        positions = _timed(rows, "Points3D:positions")
        assert positions.keys() == found.keys()
        for stamp, light in found.items():
            # As rerun holds them, in float32.
            assert positions[stamp] == [np.float32(light["position"]).tolist()]
        intensity = _timed(entities[f"/intensity/{light_id}"], "Scalars:scalars")
        assert intensity == {stamp: [light["intensity"]] for stamp, light in found.items()}
        lines_to = _timed(entities[f"/world/lights/{light_id}/to_centre"], "LineStrips3D:strips")
        assert lines_to.keys() == found.keys()
        for stamp, (strip,) in lines_to.items():
            assert strip[0] == positions[stamp][0]
            centre = strip[1] if centre is None else centre
            assert strip[1] == centre, "every line ends at the one plane centre"
        outlines = _timed(
            entities[f"/world/camera/image/shadows/{light_id}"], "LineStrips2D:strips"
        )
        assert outlines.keys() == found.keys()
        # The first frame it is gone from clears it (until it is back).
        cleared = {row["time"] for row in rows if row.get("Clear:is_recursive") is not None}
        stamps = [_ns(line["timestamp"]) for line in lines]
        gone = {now for was, now in itertools.pairwise(stamps) if was in found and now not in found}
        assert cleared == gone


@pytest.fixture(scope="module")
def estimator(recording: Path):
    with open_recording(recording / "recording.db3") as source:
        scene = prepare_scene(source)
        config = EstimatorConfig(cache_dir=recording / "cache")
        with LightEstimator(scene, source.color_intrinsics, config=config) as estimator:
            first = next(source.frames(scene.reference_frames[1]))
            yield estimator, first, estimator.estimate(first)


def test_a_light_gone_is_cleared_and_a_replay_goes_on_in_time(estimator, tmp_path: Path) -> None:
    estimator, frame, estimate = estimator
    assert estimate.lights
    light = estimate.lights[0]
    # The light in, out and back in; the recording replayed from its start at the 4th frame.
    stamps = [0.5, 0.6, 0.7, 0.5, 0.6]
    shown = [True, False, True, True, False]
    path = tmp_path / "loop.rrd"
    with viz_rerun.RunLog(viz_rerun.RerunSink(file=path), name="loop") as run:
        run.scene(estimator)
        for stamp, on in zip(stamps, shown, strict=True):
            this = LightEstimate(
                frame.index, stamp, (light,) if on else (), 1.0 - light.intensity, (1, 1, 1)
            )
            run.frame(estimator, dataclasses.replace(frame, timestamp=stamp), this)
    entities = _entities(path)
    expected = [_ns(s) for s in (0.5, 0.6, 0.7, 0.8, 0.9)]
    assert [row["time"] for row in entities["/world/camera/image"]] == expected
    rows = entities[f"/world/lights/{light.id}"]
    assert sorted(_timed(rows, "Points3D:positions")) == [expected[0], expected[2], expected[3]]
    assert sorted(_timed(rows, "Clear:is_recursive")) == [expected[1], expected[4]]
    outlines = entities[f"/world/camera/image/shadows/{light.id}"]
    assert sorted(_timed(outlines, "Clear:is_recursive")) == [expected[1], expected[4]]
    height, width = frame.color.shape[:2]
    strips = _timed(outlines, "LineStrips2D:strips")[expected[0]]
    assert strips, "the light's shadow has an outline"
    for strip in strips:
        strip = np.array(strip)
        assert (strip[0] == strip[-1]).all(), "closed"
        assert (strip >= 0.5).all() and (strip <= [width - 0.5, height - 0.5]).all()


def _error(capsys: pytest.CaptureFixture[str]) -> str:
    (line,) = capsys.readouterr().err.splitlines()
    return line


def test_bad_rerun_targets_are_one_line_before_any_work(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch
) -> None:
    common = ["estimate", str(recording / "recording.db3"), "--out", str(tmp_path / "l.jsonl")]
    (tmp_path / "folder.rrd").mkdir()
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    cases = {
        "lights.txt": "expected FILE.rrd or a viewer URL",
        str(tmp_path / "folder.rrd"): f"--rerun {tmp_path / 'folder.rrd'}: is a folder",
        None: "--rerun: no display to spawn a viewer on",
    }
    for target, problem in cases.items():
        start = time.monotonic()
        try:
            code = main([*common, "--rerun", *([target] if target else [])])
        except SystemExit as exit:  # argparse's own errors
            code = exit.code
        assert code == 2
        assert time.monotonic() - start < 1.0, "before the set-up"
        line = _error(capsys)
        assert line.startswith("lightest estimate: error: ") and problem in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.rrd"]


def test_without_rerun_sdk_rerun_is_one_line_and_the_rest_works(
    recording: Path, tmp_path: Path
) -> None:
    # rerun made unimportable, as it is where the extra is not installed.
    code = (
        "import sys; sys.modules['rerun'] = None; from lightest.cli import main; "
        "sys.exit(main(sys.argv[1:]))"
    )
    command = [sys.executable, "-c", code, "estimate", str(recording / "recording.db3")]
    command += ["--out", str(tmp_path / "l.jsonl"), "--cache", str(recording / "cache")]
    command += ["--frames", f"{SCENE.reference_frames}:{SCENE.reference_frames + 1}", "--quiet"]
    failed = subprocess.run(
        [*command, "--rerun", str(tmp_path / "r.rrd")], capture_output=True, text=True
    )
    assert failed.returncode == 2
    assert failed.stderr.strip() == (
        "lightest estimate: error: --rerun: rerun-sdk is not installed "
        "(pip install 'lightest[rerun]')"
    )
    assert not any(tmp_path.iterdir())
    worked = subprocess.run(command, capture_output=True, text=True)
    assert worked.returncode == 0, worked.stderr
    assert len((tmp_path / "l.jsonl").read_text().splitlines()) == 1


def _port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


# rerun's server saves a stream without the index a file sink ends with, which the reader warns of.
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_serve_sends_its_run_to_a_viewer(recording: Path, tmp_path: Path) -> None:
    # rerun's own server in place of a viewer, on loopback, saving what it receives.
    port = _port()
    saved = tmp_path / "received.rrd"
    # The binary itself: the `rerun` script's Python wrapper would not pass SIGINT on.
    binary = Path(rerun_cli.__file__).parent / "rerun"
    viewer = subprocess.Popen(
        [str(binary), "--bind", "127.0.0.1", "--port", str(port), "--save", str(saved)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        serve = [sys.executable, "-m", "lightest", "serve", str(recording / "recording.db3")]
        serve += ["--cache", str(recording / "cache"), "--as-fast-as-possible"]
        serve += ["--listen", f"tcp/127.0.0.1:{_port()}", "--rerun", url]
        done = subprocess.run(serve, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
    finally:
        viewer.send_signal(signal.SIGINT)
        try:
            viewer.wait(timeout=30)
        except subprocess.TimeoutExpired:
            # rerun's server now and then hangs on SIGINT (rerun-io/rerun#1843): what it
            # saved as it received is read all the same.
            viewer.kill()
            viewer.wait()
    truth = load_truth(recording)
    served = truth.frames[truth.reference_frames[1] :]
    entities = _entities(saved)
    images = entities["/world/camera/image"]
    assert [row["time"] for row in images] == [_ns(state.timestamp) for state in served]
    assert len(entities["/world/points"]) == 1
    assert {"/intensity/ambient", "/timing_ms/total", "/ratio"} <= entities.keys()


def test_serve_without_a_viewer_to_take_the_log_is_one_line(recording: Path) -> None:
    # In a process of its own: rerun's own log would go to the stderr file itself.
    url = f"rerun+http://127.0.0.1:{_port()}/proxy"
    command = [sys.executable, "-m", "lightest", "serve", str(recording / "recording.db3")]
    command += ["--cache", str(recording / "cache"), "--as-fast-as-possible"]
    command += ["--frames", f"0:{SCENE.reference_frames + 1}"]
    command += ["--listen", f"tcp/127.0.0.1:{_port()}", "--rerun", url]
    env = {name: value for name, value in os.environ.items() if name != "RUST_LOG"}
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 2
    (line,) = done.stderr.splitlines()
    assert line.startswith(f"lightest serve: error: rerun viewer {url}: "), line
