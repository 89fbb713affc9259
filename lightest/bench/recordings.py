"""Reading + decoding + registration speed per format, and peak memory against length."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lightest.bench.table import BenchRow
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings import (
    RECORDING_NAMES,
    RecordingContent,
    SourceInfo,
    StampedImage,
    StreamInfo,
    open_recording,
    write_recording,
)

if TYPE_CHECKING:
    from collections.abc import Iterator

#: Frames per second each format must sustain at 640x480 (the camera runs at 30).
TARGETS = {"bag": 300.0, "db3": 120.0}

#: Full reads per format; the median is reported (the machine is shared, timings wander).
PASSES = 3

COLOR = Intrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)
DEPTH = Intrinsics(480, 360, 430.0, 430.0, 239.5, 179.5)
EXTRINSICS = Extrinsics(np.eye(3), np.array([0.058, 0.0, 0.0]))


def bench_content(frames: int, *, seed: int = 0) -> RecordingContent:
    """A 640x480 RGB-D stream with a camera's statistics (texture, noise, depth holes), cheap
    to make, so the benchmark measures the reader rather than a renderer."""
    rng = np.random.default_rng(seed)
    texture = rng.integers(0, 255, (60, 80, 3), dtype=np.uint8)
    base = np.kron(texture, np.ones((8, 8, 1), dtype=np.uint8))
    v = np.arange(DEPTH.height, dtype=np.float64)[:, None]
    plane_mm = 900.0 + 2.5 * v + np.zeros((1, DEPTH.width))
    info = SourceInfo(
        format="bench",
        color=StreamInfo("Color", "rgb8", COLOR, frames, 30.0),
        depth=StreamInfo("Depth", "z16", DEPTH, frames, 30.0),
        depth_to_color=EXTRINSICS,
        depth_units=0.001,
    )

    def generate() -> Iterator[tuple[StampedImage, StampedImage]]:
        for i in range(frames):
            noise = rng.integers(-6, 7, base.shape)
            color = np.clip(base.astype(np.int16) + noise, 0, 255).astype(np.uint8)
            depth = plane_mm * (1 + 0.003 * rng.standard_normal(plane_mm.shape))
            depth[rng.random(depth.shape) < 0.03] = 0
            t = i / 30.0
            yield StampedImage(t, color), StampedImage(t + 0.002, depth.astype(np.uint16))

    return RecordingContent(info=info, frames=generate())


def read_all(path: Path) -> tuple[int, float]:
    """Frames read and seconds taken for one full pass."""
    with open_recording(path) as recording:
        start = time.perf_counter()
        count = sum(1 for _ in recording.frames())
        return count, time.perf_counter() - start


def _peak_rss_mb(path: Path) -> float:
    code = (
        "import resource, sys\n"
        "from lightest.bench.recordings import read_all\n"
        "read_all(__import__('pathlib').Path(sys.argv[1]))\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def run(
    *, frames: int = 90, formats: tuple[str, ...] = ("bag", "db3", "ros1", "ros2", "folder")
) -> list[BenchRow]:
    """Read speed for every format; peak memory at 1x and 10x length for the targeted ones."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="lightest-bench-") as tmp:
        for fmt in formats:
            path = Path(tmp) / RECORDING_NAMES[fmt]
            write_recording(path, bench_content(frames), fmt=fmt)
            read_all(path)  # warm the page cache and imports
            passes = [read_all(path) for _ in range(PASSES)]
            count, seconds = sorted(passes, key=lambda p: p[1])[PASSES // 2]
            rows.append(
                BenchRow(
                    "recordings",
                    f"{fmt} read+decode+register 640x480",
                    count / seconds,
                    "frames/s",
                    TARGETS.get(fmt),
                )
            )
            if fmt not in TARGETS:
                continue
            long_path = Path(tmp) / f"long-{RECORDING_NAMES[fmt]}"
            write_recording(long_path, bench_content(10 * frames, seed=1), fmt=fmt)
            short_mb, long_mb = _peak_rss_mb(path), _peak_rss_mb(long_path)
            rows.append(
                BenchRow(
                    "recordings",
                    f"{fmt} peak RSS, {frames} frames",
                    short_mb,
                    "MiB",
                    higher_is_better=False,
                )
            )
            rows.append(
                BenchRow(
                    "recordings",
                    f"{fmt} peak RSS, {10 * frames} frames",
                    long_mb,
                    "MiB",
                    target=short_mb * 1.1 + 16,
                    higher_is_better=False,
                )
            )
    return rows
