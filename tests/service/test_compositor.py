"""``lightest composite`` against a real zenoh session on loopback, the test as the server."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import zenoh

from lightest.geometry import Plane
from lightest.interfaces import Intrinsics

CAMERA = Intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5)
PLANE = Plane(np.array([0.0, 0.0, -1.0]), 1.0, np.zeros((1, 1), dtype=bool), [0.0, 0.0, 1.0])
SCENE = {"objects": [{"shape": "box", "position": [0, 0], "size": [0.1] * 3, "albedo": [1, 0, 0]}]}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _server(endpoint: str) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def _messages(stream: str) -> dict[str, bytes]:
    camera = {"schema": "lightest/camera/1", "stream": stream, **CAMERA.to_dict()}
    plane = {
        "schema": "lightest/plane/1",
        "stream": stream,
        "normal": PLANE.normal.tolist(),
        "offset": PLANE.offset,
        "centroid": PLANE.centroid.tolist(),
        "plane_to_camera": PLANE.frame.to_dict(),
    }
    return {"camera": json.dumps(camera).encode(), "plane": json.dumps(plane).encode()}


def _publish(session: zenoh.Session, stream: str, frame: int, jpeg: bytes) -> None:
    lights = {
        "schema": "lightest/lights/1",
        "stream": stream,
        "frame": frame,
        "timestamp": frame / 30,
        "published_at": time.time(),
        "lights": [
            {
                "id": 0,
                "position": [0.3, 0.0, 0.2],
                "position_plane": [0.3, 0.0, 0.8],
                "intensity": 0.7,
                "color": [1, 1, 1],
                "cct_k": None,
                "correlation": 0.9,
            }
        ],
        "ambient": 0.3,
        "ambient_color": [1, 1, 1],
        "primary_light": None,
        "ambient_spherical_harmonics": [0.0] * 27,
    }
    attachment = json.dumps({"frame": frame, "timestamp": frame / 30}).encode()
    session.put(
        f"lightest/{stream}/frame", jpeg, encoding=zenoh.Encoding.IMAGE_JPEG, attachment=attachment
    )
    session.put(
        f"lightest/{stream}/lights",
        json.dumps(lights).encode(),
        encoding=zenoh.Encoding.APPLICATION_JSON,
    )


def _start(endpoint: str, scene: Path, out: Path, log: Path) -> subprocess.Popen:
    command = [
        sys.executable,
        "-m",
        "lightest",
        "composite",
        "--stream",
        "t",
        "--objects",
        str(scene),
        "--out",
        str(out),
        "--connect",
        endpoint,
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(command, stdout=log.open("w"), stderr=subprocess.STDOUT, env=env)


def _feed_until(session, first: int, out: Path, jpeg: bytes, count: int, deadline: float) -> int:
    """Publish frames from ``first`` until ``count`` new composites exist; next frame number."""
    frame = first
    while time.monotonic() < deadline:
        _publish(session, "t", frame, jpeg)
        frame += 1
        time.sleep(0.05)
        if sum(int(p.stem.split("_")[1]) >= first for p in out.glob("composite_*.png")) >= count:
            return frame
    raise AssertionError(f"no composites from frame {first} on: {sorted(out.iterdir())}")


def test_live_compositor_renders_ignores_junk_and_resumes(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(SCENE))
    out = tmp_path / "out"
    image = np.full((CAMERA.height, CAMERA.width, 3), 128, np.uint8)
    jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
    messages = _messages("t")
    composites: list[int] = []
    with _server(endpoint) as session:
        queryables = [
            session.declare_queryable(
                f"lightest/t/{topic}",
                lambda query, topic=topic: query.reply(query.key_expr, messages[topic]),
            )
            for topic in messages
        ]
        session.declare_subscriber(
            "lightest/t/composite",
            lambda s: composites.append(json.loads(s.attachment.to_bytes())["frame"]),
        )
        process = _start(endpoint, scene, out, tmp_path / "first.log")
        try:
            frame = _feed_until(session, 0, out, jpeg, 3, time.monotonic() + 30)
            # Junk on every topic, then good frames: it keeps running and rendering. Put
            # with blocking congestion control: by default zenoh drops what follows the
            # 17 MB frame while that is still in transit, and the junk would not arrive.
            junk = [
                ("lights", b"{not json", None),
                ("lights", json.dumps({"schema": "lightest/lights/1"}).encode(), None),
                ("plane", b"[1, 2]", None),
                (
                    "frame",
                    b"x" * (17 * 1024 * 1024),
                    json.dumps({"frame": 10**6, "timestamp": 0}).encode(),
                ),
                ("frame", b"not a jpeg", b"{}"),
            ]
            for topic, payload, attachment in junk:
                session.put(
                    f"lightest/t/{topic}",
                    payload,
                    attachment=attachment,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )
            frame = _feed_until(session, frame, out, jpeg, 3, time.monotonic() + 20)
            assert process.poll() is None
        finally:
            process.send_signal(signal.SIGTERM)
            code = process.wait(timeout=20)
        first_log = (tmp_path / "first.log").read_text()
        assert code == 0, first_log
        assert "Traceback" not in first_log
        assert first_log.count("WARNING lightest.service.compositor: ignored") == len(junk), (
            first_log
        )
        # A restart mid-stream gets camera and plane by query and resumes.
        process = _start(endpoint, scene, out, tmp_path / "second.log")
        try:
            _feed_until(session, frame, out, jpeg, 3, time.monotonic() + 30)
        finally:
            process.send_signal(signal.SIGINT)
            assert process.wait(timeout=20) == 0
        for queryable in queryables:
            queryable.undeclare()
    picture = cv2.imread(str(sorted(out.glob("composite_*.png"))[0]))
    assert picture.shape == (CAMERA.height, CAMERA.width, 3)
    assert (picture[..., 2] > 150).sum() > 100  # the red box is there
    assert len(composites) >= 6  # published as JPEG on lightest/t/composite
