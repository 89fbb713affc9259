"""``lightest serve`` over loopback: lights latency to a subscriber, and its rate with 20 of them.

Topology: a zenoh router opened here, ``lightest serve`` in a child process (at the
recording's 30 frames/s for the latency, as fast as possible for the rates) and the
subscribers (client sessions, all in one other child process) connected to the router, so
every sample crosses real TCP sockets and one routing hop. Latency is the subscriber's
``time.time()`` at receipt minus the message's ``published_at`` (same host, same clock); the
first message, which sets up the route (~10 ms), is warm-up and not counted.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import zenoh

from lightest.bench.table import BenchRow
from lightest.service.schemas import MessageError, parse_json
from lightest.synth import PRESETS, generate_scene, write_synth

if TYPE_CHECKING:
    from collections.abc import Callable

#: Lights latency bound (ms, p99) and the subscribers the service must carry at full rate.
LATENCY_P99_MS = 5.0
SUBSCRIBERS = 20
#: Rate with SUBSCRIBERS attached over the rate with one, at least.
RATE_RATIO = 0.9
#: Served frames per run (after 3 reference frames).
FRAMES = 60
SCENE = PRESETS["easy"].replace(
    scale=0.5,
    reference_frames=3,
    static_frames=FRAMES,
    move_frames=0,
    switch_frames=0,
    dim_frames=0,
)


def free_endpoint() -> str:
    """A TCP endpoint on loopback that nothing listens on now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


def client_config(endpoint: str) -> zenoh.Config:
    """A zenoh client of ``endpoint`` only: no multicast scouting."""
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def subscribe(router: str, sessions: int, expect: int, out: str, timeout: float = 60.0) -> None:
    """Child process: ``sessions`` client sessions on the lights of every stream; prints
    ``ready`` once all are subscribed, writes {"latency_ms": [...], "counts": [...],
    "published_at": [...]} (of the first session) to ``out`` when each got ``expect``."""
    latency: list[float] = []
    stamps: list[float] = []
    counts = [0] * sessions
    done = threading.Event()
    lock = threading.Lock()

    def handler(index: int) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            received = time.time()
            # Only the first session parses: the others stand for clients, not for load here.
            sent = 0.0
            if index == 0:
                try:
                    sent = float(parse_json(sample.payload.to_bytes())["published_at"])
                except (MessageError, KeyError, TypeError, ValueError):
                    return  # not one of the service's messages
            with lock:
                counts[index] += 1
                if index == 0:
                    latency.append(1e3 * (received - sent))
                    stamps.append(sent)
                if min(counts) >= expect:
                    done.set()

        return on_sample

    opened = []
    for index in range(sessions):
        session = zenoh.open(client_config(router))
        opened.append((session, session.declare_subscriber("lightest/*/lights", handler(index))))
    print("ready", flush=True)
    done.wait(timeout)
    for session, _ in opened:
        session.close()
    with lock:
        report = {"latency_ms": latency, "counts": counts, "published_at": stamps}
        Path(out).write_text(json.dumps(report), encoding="utf-8")


def serve_once(root: Path, router: str, sessions: int, *, realtime: bool) -> dict:
    """One run of the recording in ``root`` with ``sessions`` subscribers: their report."""
    out = root / f"subscribers_{sessions}_{realtime}.json"
    code = (
        "import sys\nfrom lightest.bench.service import subscribe\n"
        "subscribe(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4])\n"
    )
    clients = subprocess.Popen(
        [sys.executable, "-c", code, router, str(sessions), str(FRAMES), str(out)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert clients.stdout is not None
    if clients.stdout.readline().strip() != "ready":
        msg = "the subscriber process did not start"
        raise RuntimeError(msg)
    listen = free_endpoint()
    server = [sys.executable, "-m", "lightest", "serve", str(root / "recording.db3")]
    server += ["--realtime" if realtime else "--as-fast-as-possible", "--wait-subscriber", "30"]
    server += ["--cache", str(root / "cache")]
    server += ["--listen", listen, "--connect", router]
    subprocess.run(server, check=True, capture_output=True)
    clients.wait(timeout=120)
    return json.loads(out.read_text(encoding="utf-8"))


def _rate(report: dict) -> float:
    stamps = report["published_at"]
    return (len(stamps) - 1) / max(stamps[-1] - stamps[0], 1e-9)


def run() -> list[BenchRow]:
    with tempfile.TemporaryDirectory(prefix="lightest-bench-service-") as tmp:
        root = Path(tmp)
        write_synth(root, generate_scene(SCENE, 0), fmt="db3", progress=False)
        router = free_endpoint()
        config = zenoh.Config()
        config.insert_json5("mode", '"router"')
        config.insert_json5("listen/endpoints", json.dumps([router]))
        config.insert_json5("scouting/multicast/enabled", "false")
        with zenoh.open(config):
            paced = serve_once(root, router, 1, realtime=True)
            single = serve_once(root, router, 1, realtime=False)
            crowd = serve_once(root, router, SUBSCRIBERS, realtime=False)
    latency = np.asarray(paced["latency_ms"][1:])
    rate_1, rate_n = _rate(single), _rate(crowd)
    lost = FRAMES * SUBSCRIBERS - sum(crowd["counts"])
    suite = "service"
    return [
        BenchRow(suite, "lights latency p50", float(np.percentile(latency, 50)), "ms", None, False),
        BenchRow(
            suite,
            "lights latency p99",
            float(np.percentile(latency, 99)),
            "ms",
            LATENCY_P99_MS,
            False,
        ),
        BenchRow(suite, "rate, 1 subscriber", rate_1, "frames/s"),
        BenchRow(suite, f"rate, {SUBSCRIBERS} subscribers", rate_n, "frames/s"),
        BenchRow(
            suite, f"rate ratio {SUBSCRIBERS}/1 subscribers", rate_n / rate_1, "x", RATE_RATIO
        ),
        BenchRow(
            suite, f"lights lost, {SUBSCRIBERS} subscribers", float(lost), "messages", 0.0, False
        ),
    ]
