"""``lightest serve`` over real zenoh sessions on loopback: separate processes, no mocks.

The clients are ``subscriber.py`` processes that import nothing from lightest.
"""

from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from lightest.service.serve import load_config
from lightest.synth import load_truth

HERE = Path(__file__).resolve().parent
SCHEMAS = HERE.parents[1] / "lightest" / "schemas"


def _port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def _serve(recording: Path, *options: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "lightest", "-v", "serve", str(recording / "recording.db3")]
    command += ["--cache", str(recording / "cache"), *options]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _subscribe(out: Path, *options: str) -> subprocess.Popen:
    command = [sys.executable, str(HERE / "subscriber.py"), "--schemas", str(SCHEMAS)]
    command += ["--out", str(out), *options]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    if "--query" not in options:
        assert process.stdout.readline().strip() == "ready"
    return process


def _finish(process: subprocess.Popen, timeout: float = 120.0) -> tuple[int, str]:
    _, err = process.communicate(timeout=timeout)
    return process.returncode, err or ""


def _served_frames(recording: Path) -> list[int]:
    truth = load_truth(recording)
    return list(range(truth.reference_frames[1], len(truth.frames)))


@pytest.mark.parametrize("budget", [(), ("--budget", "12")], ids=["default", "budget 12"])
def test_subscriber_receives_every_frame_valid(
    short_recording: Path, tmp_path: Path, budget: tuple[str, ...]
) -> None:
    # At the recording's rate: frames go out with CongestionControl.DROP, so that a slow
    # client loses samples rather than slowing the loop, and as fast as the estimator goes
    # (a held frame takes 10 ms) one JPEG in 20 was dropped on two busy cores.
    port = _port()
    server = _serve(
        short_recording,
        *("--listen", _endpoint(port), "--wait-subscriber", "60"),
        "--publish-frames",
        *budget,
    )
    expect = str(len(_served_frames(short_recording)))
    client = _subscribe(
        tmp_path / "r.json",
        *("--connect", _endpoint(port), "--stream", "default", "--expect", expect),
        *("--expect-frames", expect),
    )
    code, err = _finish(server)
    assert code == 0, err
    assert _finish(client)[0] == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["invalid"] == []
    assert report["lights"] == [["default", f] for f in _served_frames(short_recording)]
    assert report["frames"] == report["lights"]
    assert (report["camera"], report["plane"]) == (1, 1)
    assert "Traceback" not in err
    # Realtime: how late after its frame was due each frame's lights went out.
    late = re.search(r"lights put ([\d.]+) ms after .* due at the median, ([\d.]+) ms at p99", err)
    assert late is not None, err
    assert 0 <= float(late[1]) <= float(late[2]) < 1e3 * len(_served_frames(short_recording))
    # The frame path's own time, the frame that waited for its lights left out: well under
    # the whole solve the first frame waits for (tenths of a second and more here).
    took = re.search(r"lights took ([\d.]+) ms at the median, ([\d.]+) ms at p99", err)
    assert took is not None, err
    assert 0 < float(took[1]) <= float(took[2]) < 250


def test_late_joiner_queries_then_sigterm(short_recording: Path, tmp_path: Path) -> None:
    port = _port()
    server = _serve(short_recording, "--listen", _endpoint(port), "--loop", "--stream", "late")
    deadline = time.monotonic() + 30
    replies: dict = {}
    while len(replies) < 3 and time.monotonic() < deadline:
        time.sleep(0.3)
        out = tmp_path / "q.json"
        query = _subscribe(
            out, *("--connect", _endpoint(port), "--stream", "late", "--query", "--timeout", "2")
        )
        assert _finish(query)[0] == 0
        report = json.loads(out.read_text())
        assert report["invalid"] == []
        replies = report["replies"]
    assert set(replies) == {f"lightest/late/{name}" for name in ("camera", "plane", "lights")}
    assert replies["lightest/late/lights"]["frame"] in _served_frames(short_recording)
    assert replies["lightest/late/camera"]["width"] == load_truth(short_recording).color.width
    server.send_signal(signal.SIGTERM)
    code, err = _finish(server)
    assert code == 0
    assert "Traceback" not in err


def test_two_streams_through_a_router(short_recording: Path, tmp_path: Path) -> None:
    router_port = _port()
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps([_endpoint(router_port)]))
    config.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(config):
        # A client only talks to the router: everything it gets was routed.
        client = _subscribe(
            tmp_path / "r.json",
            *("--connect", _endpoint(router_port), "--mode", "client", "--expect", "12"),
        )
        servers = [
            _serve(
                short_recording,
                *("--stream", name, "--listen", _endpoint(_port())),
                *("--connect", _endpoint(router_port), "--as-fast-as-possible"),
                *("--wait-subscriber", "60"),
            )
            for name in ("left", "right")
        ]
        for server in servers:
            code, err = _finish(server)
            assert code == 0, err
        assert _finish(client)[0] == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["invalid"] == []
    frames = _served_frames(short_recording)
    for name in ("left", "right"):
        assert [f for s, f in report["lights"] if s == name] == frames
    assert (report["camera"], report["plane"]) == (2, 2)


def test_sigint_during_realtime_replay_exits_cleanly(short_recording: Path, tmp_path) -> None:
    port = _port()
    server = _serve(short_recording, "--listen", _endpoint(port), "--loop", "--stream", "int")
    # Once its lights arrive it is replaying (a fixed wait raced the set-up on a busy machine).
    client = _subscribe(
        tmp_path / "r.json", *("--connect", _endpoint(port), "--stream", "int", "--expect", "2")
    )
    assert _finish(client)[0] == 0
    assert server.poll() is None
    server.send_signal(signal.SIGINT)
    code, err = _finish(server)
    assert code == 0
    assert "Traceback" not in err


def test_default_config_is_a_loopback_peer_without_multicast() -> None:
    config = load_config()
    assert json.loads(config.get_json("mode")) == "peer"
    endpoints = json.loads(config.get_json("listen/endpoints"))
    assert endpoints and all(e.startswith("tcp/127.0.0.1:") for e in endpoints)
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    endpoint = "tcp/127.0.0.1:7999"
    assert json.loads(load_config(listen=[endpoint]).get_json("listen/endpoints")) == [endpoint]
