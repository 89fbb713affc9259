"""``lightest serve --loop`` for a long while: memory, threads and descriptors stay flat, and
a subscriber that keeps up loses nothing, while a compositor runs and clients come and go.

Topology: ``lightest serve --loop --realtime`` in a child process listening on loopback, a
real ``lightest composite`` connected to it for the whole run, one client session here that
reads every lights message (the one that keeps up), and every few seconds another client
session that subscribes to lights and frames, asks for the camera and leaves. The service's
process and its children (the solver) are sampled from ``/proc``: resident memory, threads
and open descriptors. Growth is measured from the end of the warm-up (the first fifth of
the run: caches, zenoh's buffers and the allocator's arenas fill there) to the end.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

from lightest.bench.service import SCENE, client_config, free_endpoint
from lightest.bench.table import BenchRow
from lightest.service.schemas import MessageError, parse_json
from lightest.synth import generate_scene, write_synth

#: Seconds of the run by default (the issue's 20 minutes); ``run(seconds=...)`` for less.
SOAK_S = 1200.0
#: Seconds between samples of the service's processes, and between clients joining.
SAMPLE_S = 5.0
CHURN_S = 5.0
#: Seconds the service's set-up may take before it listens.
SETUP_S = 120.0
#: Share of the run that is warm-up.
WARM_UP = 0.2
#: Most growth (MB of resident memory) after the warm-up that counts as flat.
FLAT_MB = 20.0


@dataclass(frozen=True)
class SoakReport:
    """A run: ``samples`` (seconds from the start, usage); the lights messages the keeper
    ``received`` and ``missed``; how many clients ``churned`` (came and went)."""

    samples: list[tuple[float, Usage]]
    received: int
    missed: int
    churned: int


@dataclass(frozen=True)
class Usage:
    """One sample of a process and its children: resident MB, threads, descriptors."""

    rss_mb: float
    threads: int
    fds: int


def process_tree(pid: int) -> list[int]:
    """``pid`` and its descendants, from ``/proc``."""
    parents: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:  # gone meanwhile
            continue
        # The command name is in parentheses and may hold spaces: the fields follow it.
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        parents.setdefault(parent, []).append(int(entry))
    tree, todo = [], [pid]
    while todo:
        current = todo.pop()
        tree.append(current)
        todo.extend(parents.get(current, []))
    return tree


def usage(pid: int) -> Usage:
    """Resident memory, threads and open descriptors of ``pid`` and its children."""
    rss_kb, threads, fds = 0, 0, 0
    for member in process_tree(pid):
        try:
            status = Path(f"/proc/{member}/status").read_text()
            fds += len(os.listdir(f"/proc/{member}/fd"))
        except OSError:
            continue
        fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
        rss_kb += int(fields["VmRSS"].split()[0])
        threads += int(fields["Threads"])
    return Usage(rss_kb / 1024, threads, fds)


class _Keeper:
    """The subscriber that keeps up: counts lights messages and the frames it missed (a
    frame that is not the next one, a wrap to the recording's first frame excepted)."""

    def __init__(self, first: int) -> None:
        self.first = first
        self.received = 0
        self.missed = 0
        self._last: int | None = None
        self._lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        try:
            frame = int(parse_json(sample.payload.to_bytes())["frame"])
        except (MessageError, KeyError, TypeError, ValueError):
            return
        with self._lock:
            self.received += 1
            if self._last is not None and frame != self._last + 1 and frame != self.first:
                self.missed += max(frame - self._last - 1, 1)
            self._last = frame


def _client(endpoint: str, *, wait: float = 0.0) -> zenoh.Session:
    """A client session of ``endpoint``, tried for up to ``wait`` seconds (the service
    listens once its set-up is done)."""
    config = client_config(endpoint)
    deadline = time.monotonic() + wait
    while True:
        try:
            return zenoh.open(config)
        except zenoh.ZError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def _stop(process: subprocess.Popen[bytes]) -> None:
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def soak(root: Path, seconds: float) -> SoakReport:
    """One run of ``seconds``: the samples, the keeper's counts and the churned clients."""
    recording = write_synth(root, generate_scene(SCENE, 0), fmt="db3", progress=False)
    objects = root / "objects.json"
    box = {"shape": "box", "position": [0.0, 0.0], "size": [0.1, 0.1, 0.1], "albedo": [0.5] * 3}
    objects.write_text(json.dumps({"objects": [box]}), encoding="utf-8")
    endpoint = free_endpoint()
    lightest = [sys.executable, "-m", "lightest"]
    serve = subprocess.Popen(
        [
            *(*lightest, "serve", str(recording), "--loop", "--realtime", "--publish-frames"),
            *("--listen", endpoint, "--cache", str(root / "cache"), "--stream", "soak"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    keeper = _Keeper(first=SCENE.reference_frames)
    samples: list[tuple[float, Usage]] = []
    churned = 0
    composite = None
    try:
        with _client(endpoint, wait=SETUP_S) as session:
            session.declare_subscriber("lightest/soak/lights", keeper)
            composite = subprocess.Popen(
                [
                    *(*lightest, "composite", "--stream", "soak", "--connect", endpoint),
                    *("--objects", str(objects), "--out", str(root / "composite")),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            start = time.monotonic()
            next_sample = next_churn = start
            while (now := time.monotonic()) - start < seconds:
                if serve.poll() is not None:
                    msg = f"lightest serve exited with {serve.returncode} during the soak"
                    raise RuntimeError(msg)
                if now >= next_sample:
                    samples.append((now - start, usage(serve.pid)))
                    next_sample += SAMPLE_S
                if now >= next_churn:
                    with _client(endpoint) as visitor:
                        visitor.declare_subscriber("lightest/soak/lights", lambda _: None)
                        visitor.declare_subscriber("lightest/soak/frame", lambda _: None)
                        list(visitor.get("lightest/soak/camera", timeout=2.0))
                    churned += 1
                    next_churn += CHURN_S
                time.sleep(0.2)
    finally:
        if composite is not None:
            _stop(composite)
        _stop(serve)
    return SoakReport(samples, keeper.received, keeper.missed, churned)


def run(*, seconds: float = SOAK_S) -> list[BenchRow]:
    """The suite's rows: growth after the warm-up, threads and descriptors, lost messages."""
    with tempfile.TemporaryDirectory(prefix="lightest-bench-soak-") as tmp:
        report = soak(Path(tmp), seconds)
    samples = report.samples
    warm = [u for t, u in samples if t >= WARM_UP * seconds] or [samples[-1][1]]
    first, last = warm[0], warm[-1]
    peak = max(u.rss_mb for _, u in samples)
    minutes = f"{seconds / 60:g} min"

    def row(case: str, value: float, unit: str, target: float | None = None) -> BenchRow:
        return BenchRow("soak", f"serve --loop, {minutes}: {case}", value, unit, target, False)

    return [
        row("resident memory after warm-up", first.rss_mb, "MB"),
        row("resident memory, peak", peak, "MB"),
        row("memory growth after warm-up", last.rss_mb - first.rss_mb, "MB", FLAT_MB),
        row("thread growth after warm-up", last.threads - first.threads, "", 0),
        row("descriptor growth after warm-up", last.fds - first.fds, "", 0),
        row("lights messages received", report.received, ""),
        row("lights lost by a subscriber that keeps up", report.missed, "", 0),
        row("clients that came and went", report.churned, ""),
    ]
