"""The soak suite's instruments: a process tree's usage from /proc, and the keeper's count."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import NamedTuple

from lightest.bench.soak import _Keeper, process_tree, usage


class _Sample(NamedTuple):
    """What the keeper reads of a zenoh sample."""

    payload: _Payload


class _Payload(NamedTuple):
    data: bytes

    def to_bytes(self) -> bytes:
        return self.data


def test_usage_counts_a_process_and_its_children() -> None:
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert child.pid in process_tree(os.getpid())
        alone, both = usage(child.pid), usage(os.getpid())
        assert alone.rss_mb > 1 and alone.threads >= 1 and alone.fds >= 3
        assert both.rss_mb > alone.rss_mb and both.threads > alone.threads
        assert both.fds > alone.fds
    finally:
        child.kill()
        child.wait()


def test_the_keeper_counts_missed_frames_but_not_wraps() -> None:
    keeper = _Keeper(first=3)
    for frame in (3, 4, 5, 8, 9, 3, 4, 6):
        keeper(_Sample(_Payload(json.dumps({"frame": frame}).encode())))  # type: ignore[arg-type]
    keeper(_Sample(_Payload(b"[[[not json")))  # type: ignore[arg-type]
    assert (keeper.received, keeper.missed) == (8, 3)
