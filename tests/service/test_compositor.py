"""``lightest composite`` against a real zenoh session on loopback, the test as the server."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import pytest
import zenoh

from lightest.composite import load_scene
from lightest.geometry import Plane
from lightest.interfaces import Intrinsics
from lightest.service import run_compositor
from lightest.service.certs import make_certs
from lightest.service.compositor import DropLog, zenoh_config
from lightest.service.serve import DEFAULT_CONFIG, load_config

if TYPE_CHECKING:
    from collections.abc import Iterator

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


def _secure_server(certs: Path, endpoint: str) -> zenoh.Session:
    """The estimator's session of the secure profile (``lightest certs``)."""
    return zenoh.open(load_config(certs / "estimator.json5", listen=[endpoint]))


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


def _lights(stream: str, frame: int) -> dict:
    """A valid lights message of ``frame``: one light beside the box, some ambient."""
    return {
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


def _publish(session: zenoh.Session, stream: str, frame: int, jpeg: bytes) -> None:
    attachment = json.dumps({"frame": frame, "timestamp": frame / 30}).encode()
    session.put(
        f"lightest/{stream}/frame", jpeg, encoding=zenoh.Encoding.IMAGE_JPEG, attachment=attachment
    )
    session.put(
        f"lightest/{stream}/lights",
        json.dumps(_lights(stream, frame)).encode(),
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


def _dropped(lines: list[str]) -> int:
    """How many messages the compositor's warnings say it dropped."""
    total = 0
    for line in lines:
        if match := re.search(r"dropped (a|\d+) lightest/\S+ messages?", line):
            total += 1 if match[1] == "a" else int(match[1])
    return total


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
        assert _dropped(first_log.splitlines()) == len(junk), first_log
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


@contextlib.contextmanager
def _in_process(
    tmp_path: Path, certs: Path | None = None
) -> Iterator[tuple[zenoh.Session, Path, str]]:
    """A server session answering camera and plane queries, and ``run_compositor`` of stream
    ``t`` connected to it on a thread of this process (its warnings reach caplog), with the
    endpoint; with ``certs`` (of ``make_certs``), in the secure profile. On exit the
    compositor is stopped and must have ended without an exception."""
    protocol = "tcp" if certs is None else "tls"
    endpoint = f"{protocol}/127.0.0.1:{_free_port()}"
    client = None if certs is None else certs / "compositor.json5"
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(SCENE))
    out = tmp_path / "out"
    messages = _messages("t")
    stop, failures = threading.Event(), []

    def run() -> None:
        try:
            objects = load_scene(scene)
            run_compositor("t", objects, out, config=client, connect=[endpoint], stop=stop)
        except BaseException as err:
            failures.append(err)
            raise

    server = _server(endpoint) if certs is None else _secure_server(certs, endpoint)
    with server as session:
        for topic in messages:
            session.declare_queryable(
                f"lightest/t/{topic}",
                lambda query, topic=topic: query.reply(query.key_expr, messages[topic]),
            )
        thread = threading.Thread(target=run)
        thread.start()
        try:
            yield session, out, endpoint
        finally:
            stop.set()
            thread.join(30)
    assert not thread.is_alive()
    assert not failures


def _jpeg(width: int = CAMERA.width, height: int = CAMERA.height) -> bytes:
    image = np.full((height, width, 3), 128, np.uint8)
    return cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()


def _put(session: zenoh.Session, topic: str, payload: bytes, attachment: bytes | None) -> None:
    """Put on ``lightest/t/<topic>``, blocking rather than dropping when zenoh is busy."""
    session.put(
        f"lightest/t/{topic}",
        payload,
        attachment=attachment,
        congestion_control=zenoh.CongestionControl.BLOCK,
    )


def _rendered(out: Path) -> set[int]:
    return {int(path.stem.split("_")[1]) for path in out.glob("composite_*.png")}


def _hostile(jpeg: bytes) -> tuple[list[tuple[str, bytes, bytes | None]], list[int], list[int]]:
    """The hostile messages of issue 24 §4 and more, as (topic, payload, attachment), with the
    frame numbers of the lights and of the frames among them: a valid partner of each number
    makes a junk message that got through render."""
    camera = json.loads(_messages("t")["camera"])
    plane = json.loads(_messages("t")["plane"])
    light = _lights("t", 0)["lights"][0]
    lights_frames, frame_frames = iter(range(1000, 1032)), iter(range(2000, 2032))
    used_lights: list[int] = []
    used_frames: list[int] = []

    def lights(edit: Any = None, *, text: tuple[str, str] | None = None) -> bytes:
        used_lights.append(next(lights_frames))
        message = _lights("t", used_lights[-1])
        if edit is not None:
            edit(message)
        encoded = json.dumps(message)
        if text is not None:  # tokens json.dumps would not write
            assert text[0] in encoded
            encoded = encoded.replace(*text, 1)
        return encoded.encode()

    def attachment(**meta: Any) -> bytes:
        used_frames.append(next(frame_frames))
        return json.dumps({"frame": used_frames[-1], "timestamp": 1.0, **meta}).encode()

    def edited(message: dict, **changes: Any) -> bytes:
        return json.dumps({**message, **changes}).encode()

    def transform(rotation: np.ndarray, translation: list[float]) -> dict:
        return {"rotation": rotation.tolist(), "translation": translation}

    png = cv2.imencode(".png", np.zeros((CAMERA.height, CAMERA.width, 3), np.uint8))[1].tobytes()
    junk: list[tuple[str, bytes, bytes | None]] = [
        # Issue 24 §4, as reported.
        ("camera", edited(camera, distortion="x"), None),
        ("lights", b"[" * 100000, None),
        ("frame", jpeg, b"[" * 100000),
        ("lights", lights(lambda m: m.update(frame=10**300)), None),
        ("frame", jpeg, json.dumps({"frame": 10**300, "timestamp": 0}).encode()),
        ("camera", edited(camera, fx=0), None),
        ("camera", edited(camera, fx=1.0).replace(b"1.0", b"NaN", 1), None),
        ("lights", lights(lambda m: m["lights"][0].update(intensity=-5)), None),
        ("lights", lights(lambda m: m.update(ambient=-1)), None),
        ("lights", lights(lambda m: m["lights"][0].update(position=[1e308, 0, 1])), None),
        ("lights", lights(lambda m: m.update(lights=[light] * 2000)), None),
        # Wrong types, missing fields, huge numbers, NaN tokens.
        ("lights", lights(lambda m: m.update(lights=[light] * 100)), None),
        ("lights", lights(lambda m: m.update(lights="x")), None),
        ("lights", lights(lambda m: m.update(frame=str(m["frame"]))), None),
        ("lights", lights(lambda m: m.update(frame=True)), None),
        ("lights", lights(lambda m: m["lights"][0].update(intensity="0.5")), None),
        ("lights", lights(lambda m: m["lights"][0].update(position={"x": 1})), None),
        ("lights", lights(lambda m: m.pop("ambient")), None),
        ("lights", lights(lambda m: m.update(frame=1e20)), None),
        ("lights", lights(lambda m: m.update(timestamp=12.5), text=("12.5", "1e999")), None),
        ("lights", lights(text=('"ambient": 0.3', '"ambient": NaN')), None),
        ("lights", lights(text=('"intensity": 0.7', '"intensity": Infinity')), None),
        ("lights", lights(text=('"position": [0.3', '"position": [-Infinity')), None),
        ("lights", lights(lambda m: m.update(stream="a/b")), None),
        # Unknown schema, oversized, deep, not JSON at all.
        ("lights", lights(lambda m: m.update(schema="lightest/lights/2")), None),
        ("lights", _messages("t")["camera"], None),
        ("lights", lights() + b" " * (256 * 1024), None),
        ("lights", lights(lambda m: m.update(lights=[[[[[[[[[[]]]]]]]]]])), None),
        ("lights", b"\xff\xfe\xff" * 10, None),
        ("lights", b"{not json", None),
        ("camera", edited(camera, width="160"), None),
        ("camera", edited(camera, width=10**6), None),
        ("camera", edited(camera, distortion={"model": "none", "coeffs": [0, 0, 0]}), None),
        ("camera", b"[1, 2]", None),
        ("plane", edited(plane, plane_to_camera=transform(np.eye(3), [1e308, 0, 0])), None),
        ("plane", edited(plane, plane_to_camera=transform(2 * np.eye(3), [0, 0, 1])), None),
        ("plane", b"null", None),
        ("frame", jpeg, attachment(frame=-1)),
        ("frame", jpeg, attachment(frame=3.5)),
        ("frame", jpeg, attachment(frame=True)),
        ("frame", jpeg, json.dumps({"frame": 2999}).encode()),
        ("frame", jpeg, attachment(timestamp="NaN").replace(b'"NaN"', b"NaN")),
        ("frame", jpeg, None),
        ("frame", b"not a jpeg", attachment()),
        ("frame", png, attachment()),
        ("frame", jpeg[: len(jpeg) // 2], attachment()),
    ]
    return junk, used_lights, used_frames


def test_hostile_messages_are_dropped_with_bounded_warnings(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    jpeg = _jpeg()
    junk, lights_frames, frame_frames = _hostile(jpeg)
    flood = 300
    with caplog.at_level(logging.WARNING, logger="lightest.service.compositor"):
        with _in_process(tmp_path) as (session, out, _):
            first = _feed_until(session, 0, out, jpeg, 1, time.monotonic() + 30)
            for _ in range(flood):  # faster than it reads: the inbox overflows too
                _put(session, "lights", b"{not json", None)
            time.sleep(1.0)
            for frame in lights_frames:
                _put(session, "frame", jpeg, json.dumps({"frame": frame, "timestamp": 0}).encode())
            for frame in frame_frames:
                _put(session, "lights", json.dumps(_lights("t", frame)).encode(), None)
            for topic, payload, attachment in junk:
                _put(session, topic, payload, attachment)
                time.sleep(0.005)
            _feed_until(session, 5000, out, jpeg, 1, time.monotonic() + 20)
        warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    rendered = _rendered(out)
    assert all(frame < first or frame >= 5000 for frame in rendered), sorted(rendered)
    assert 5000 in rendered
    # Each junk message counted once, in a handful of lines (a line per kind, then counts).
    assert _dropped(warnings) == flood + len(junk), warnings
    assert len(warnings) <= 12, warnings
    assert all(len(line) < 400 for line in warnings), warnings


def test_secure_compositor_never_sees_a_clients_forged_lights(tmp_path: Path) -> None:
    """Issue 24 §5: in the secure profile a forged lights + frame pair from a peer with the
    client certificate is not rendered, and its forged composite never reaches a client
    subscriber, which does receive the compositor's (the estimator's access control)."""
    certs = tmp_path / "certs"
    make_certs(certs)
    jpeg = _jpeg()
    composites: list[bytes] = []
    with (
        _in_process(tmp_path, certs) as (session, out, endpoint),
        zenoh.open(load_config(certs / "client.json5", connect=[endpoint])) as forger,
        zenoh.open(load_config(certs / "client.json5", connect=[endpoint])) as viewer,
    ):
        viewer.declare_subscriber(
            "lightest/t/composite", lambda sample: composites.append(sample.payload.to_bytes())
        )
        deadline = time.monotonic() + 30
        frame = 0
        while (len(_rendered(out)) < 3 or len(composites) < 3) and time.monotonic() < deadline:
            _publish(forger, "t", 99999, jpeg)
            _put(forger, "composite", jpeg, None)
            _publish(session, "t", frame, jpeg)
            frame += 1
            time.sleep(0.05)
        _put(forger, "composite", jpeg, None)
        time.sleep(0.5)  # the forger's last composite has had time to arrive
    rendered = _rendered(out)
    assert len(rendered) >= 3
    assert 99999 not in rendered
    assert len(composites) >= 3
    # The compositor's pictures (its JPEG of the rendered box), never the forger's grey frame.
    assert jpeg not in composites
    assert all(payload.startswith(b"\xff\xd8") for payload in composites)


def test_frames_of_another_size_make_the_camera_asked_for_again(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    jpeg = _jpeg()
    wrong = json.loads(_messages("t")["camera"]) | {"width": 320, "height": 240}
    with caplog.at_level(logging.WARNING, logger="lightest.service.compositor"):
        with _in_process(tmp_path) as (session, out, _):
            frame = _feed_until(session, 0, out, jpeg, 1, time.monotonic() + 30)
            _put(session, "camera", json.dumps(wrong).encode(), None)
            time.sleep(0.2)
            _feed_until(session, frame, out, jpeg, 3, time.monotonic() + 20)
        asked = [r.getMessage() for r in caplog.records if "asking for" in r.getMessage()]
    assert asked == [
        f"frame {frame} is 160x120, not the camera's 320x240: asking for lightest/t/camera again"
    ]


def test_drop_log_writes_a_line_per_kind_and_period(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    drops = DropLog(5.0, clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="lightest.service.compositor"):
        for k in range(1000):
            drops.drop("lightest/s/lights", f"reason {k}")
            now[0] += 0.001
        drops.drop("lightest/s/frame", "bad")
        drops.flush()  # 1 s in: nothing to say yet
        now[0] = 5.0
        drops.flush()
        now[0] = 10.0
        drops.flush()  # nothing new for lights: forgotten, so the next drop is logged at once
        drops.drop("lightest/s/lights", "again")
        drops.flush(final=True)
    assert [r.getMessage() for r in caplog.records] == [
        "dropped a lightest/s/lights message: reason 0",
        "dropped a lightest/s/frame message: bad",
        "dropped 999 lightest/s/lights messages in 5.0 s: reason 999",
        "dropped a lightest/s/lights message: again",
    ]


def test_composite_defaults_to_the_local_serve_without_scouting() -> None:
    serve_listens = zenoh.Config.from_file(str(DEFAULT_CONFIG)).get_json("listen/endpoints")
    for connect, expected in [([], json.loads(serve_listens)), (["tcp/127.0.0.1:9"], None)]:
        config = zenoh_config(connect=connect)
        assert json.loads(config.get_json("connect/endpoints")) == (expected or connect)
        assert json.loads(config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
        assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    assert json.loads(serve_listens) == ["tcp/127.0.0.1:7447"]
