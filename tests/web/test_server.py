"""The relay of ``lightest web`` without a browser: its events, its late-joiner replay and
backlog, its files, and the command line's bad input."""

from __future__ import annotations

import base64
import http.client
import json
import socket
import threading
import time
from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest

from lightest.cli import main
from lightest.service.schemas import MessageError
from lightest.web.server import (
    BACKLOG,
    Relay,
    WebError,
    event,
    frame_event,
    load_assets,
    run_web,
)

if TYPE_CHECKING:
    from pathlib import Path

JPEG = cv2.imencode(".jpg", np.full((4, 6, 3), 90, np.uint8))[1].tobytes()
ATTACHMENT = json.dumps({"frame": 7, "timestamp": 0.25}).encode()


def _data(item: bytes) -> tuple[str, str]:
    """The event name and data an EventSource gives for one event (data lines joined)."""
    lines = item.decode().split("\n")
    assert lines[-2:] == ["", ""]  # an event ends with an empty line
    name = lines[0].removeprefix("event: ")
    return name, "\n".join(line.removeprefix("data: ") for line in lines[1:-2])


def test_event_keeps_every_line_of_the_payload() -> None:
    item = event("lights", b'{"a":\r\n1,\r"b":\n2}')
    assert item == b'event: lights\ndata: {"a":\ndata: 1,\ndata: "b":\ndata: 2}\n\n'
    assert json.loads(_data(item)[1]) == {"a": 1, "b": 2}


def test_frame_event_carries_the_jpeg_and_its_attachment() -> None:
    name, data = _data(frame_event(JPEG, ATTACHMENT))
    message = json.loads(data)
    assert (name, message["frame"], message["timestamp"]) == ("frame", 7, 0.25)
    assert base64.b64decode(message["jpeg"]) == JPEG


@pytest.mark.parametrize(
    ("payload", "attachment", "reason"),
    [
        (b"not a jpeg", ATTACHMENT, "not a JPEG"),
        (JPEG, None, "not JSON"),
        (JPEG, json.dumps({"frame": -1, "timestamp": 0}).encode(), "frame"),
        (b"\xff\xd8" + bytes(16 * 1024 * 1024), ATTACHMENT, "more than"),
    ],
    ids=["not jpeg", "no attachment", "negative frame", "too large"],
)
def test_frame_event_refuses_bad_frames(
    payload: bytes, attachment: bytes | None, reason: str
) -> None:
    with pytest.raises(MessageError, match=reason):
        frame_event(payload, attachment)


def test_a_late_page_gets_the_latest_of_each_topic_in_order() -> None:
    relay = Relay(b'{"stream": "s"}')
    early = relay.open()
    for frame in range(40):
        relay.put("lights", event("lights", b"%d" % frame))
        relay.put("frame", event("frame", b"%d" % frame))
    relay.put("plane", event("plane", b"p"))
    relay.put("camera", event("camera", b"c"))
    late = relay.open()
    got = [_data(item) for item in relay.wait(late, timeout=1)]
    assert got == [
        ("hello", '{"stream": "s"}'),
        ("camera", "c"),
        ("plane", "p"),
        ("lights", "39"),
        ("frame", "39"),
    ]
    # The early page fell behind: the newest lights and frames only, camera and plane kept.
    names = [_data(item)[0] for item in relay.wait(early, timeout=1)]
    assert names.count("lights") == BACKLOG["lights"]
    assert names.count("frame") == BACKLOG["frame"]
    assert names[:3] == ["hello", "camera", "plane"]
    assert relay.wait(early, timeout=0.05) == []
    relay.close()
    assert relay.wait(late, timeout=5) == []


def test_missing_three_js_is_named(tmp_path: Path) -> None:
    assets = load_assets()
    assert {"/", "/page.js", "/three/three.module.js", "/three/LICENSE"} <= set(assets)
    static = tmp_path / "static"
    static.mkdir()
    for name in ("index.html", "page.js"):
        (static / name).write_bytes(assets["/" if name == "index.html" else f"/{name}"][0])
    with pytest.raises(WebError, match=r"three\.module\.js is missing \(make setup fetches three"):
        load_assets(static)


@pytest.mark.parametrize(
    ("host", "status"),
    [("127.0.0.1:{port}", 200), ("localhost:{port}", 200), ("evil.example:{port}", 403)],
)
def test_on_loopback_only_local_host_names_get_the_page(host: str, status: int) -> None:
    stop = threading.Event()
    urls: list[str] = []
    thread = threading.Thread(
        target=run_web,
        args=("s", ()),
        kwargs={"port": 0, "connect": ["tcp/127.0.0.1:1"], "stop": stop, "ready": urls.append},
    )
    thread.start()
    try:
        deadline = time.monotonic() + 30
        while not urls and thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.01)
        port = int(urls[0].rsplit(":", 1)[1].strip("/"))
        connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        connection.request("GET", "/", headers={"Host": host.format(port=port)})
        response = connection.getresponse()
        assert response.status == status
        if status == 200:
            assert b'<script type="module" src="/page.js">' in response.read()
        connection.close()
    finally:
        stop.set()
        thread.join(timeout=30)
    assert not thread.is_alive()


def test_port_taken_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["web", "--port", str(port), "--connect", "tcp/127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"lightest web: error: cannot serve on 127.0.0.1:{port}: "), err
    assert "\n" not in err


@pytest.mark.parametrize(
    ("args", "problem"),
    [
        (("--port", "70000"), "--port: expected a port number 0-65535"),
        (("--port", "http"), "--port: expected a port number 0-65535"),
        (("--stream", "a/b"), "--stream"),
        (("--connect", "junk"), "--connect"),
        (("--exposure", "nan"), "--exposure"),
    ],
)
def test_bad_arguments_are_one_line_exit_2(
    args: tuple[str, ...], problem: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["web", *args])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert problem in err
    assert "\n" not in err


@pytest.mark.parametrize(
    ("args", "problem"),
    [
        (("--objects", "{missing}"), "cannot read the scene"),
        (("--host", "no-such-host.invalid"), "cannot serve on no-such-host.invalid:"),
    ],
)
def test_bad_objects_or_host_are_one_line_exit_2(
    args: tuple[str, ...], problem: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [arg.format(missing=tmp_path / "missing.json") for arg in args]
    assert main(["web", *argv, "--port", "0", "--connect", "tcp/127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("lightest web: error: ") and problem in err, err
    assert "\n" not in err
