"""Compositor speed at 640x480: shadow pass, differential shading and read-back per frame."""

from __future__ import annotations

import time

import numpy as np

from lightest.bench.table import BenchRow
from lightest.composite import Compositor, Lighting, PointLight, VirtualObject
from lightest.geometry import Plane
from lightest.interfaces import Intrinsics

#: Frames per second the live compositor must sustain (the camera runs at 30).
TARGET_FPS = 30.0

CAMERA = Intrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)
#: A table 1.2 m ahead, tilted 45 degrees away, as the default recording sees it.
PLANE = Plane(
    np.array([0.0, -np.sqrt(0.5), -np.sqrt(0.5)]),
    np.sqrt(0.5) * 1.2,
    np.zeros((1, 1), dtype=bool),
    np.array([0.0, 0.0, 1.2]),
)
OBJECTS = (
    VirtualObject("capsule", (-0.2, 0.0), (0.07, 0.07, 0.2), (0.7, 0.05, 0.04)),
    VirtualObject("box", (0.1, -0.1), (0.1, 0.1, 0.1), (0.35, 0.2, 0.09), yaw_deg=30.0),
    VirtualObject("sphere", (0.15, 0.2), (0.12, 0.12, 0.12), (0.5, 0.5, 0.5)),
)


def run(*, frames: int = 60) -> list[BenchRow]:
    """Median-free throughput over ``frames`` composites with two moving lights (the
    shadow maps are redrawn every frame, as they are live)."""
    rng = np.random.default_rng(0)
    color = rng.integers(0, 255, (CAMERA.height, CAMERA.width, 3), dtype=np.uint8)
    frame = PLANE.frame
    with Compositor(CAMERA, frame, OBJECTS) as compositor:

        def lighting(i: int) -> Lighting:
            angle = 0.05 * i
            first = frame.apply(np.array([np.cos(angle), np.sin(angle), 1.5]))
            second = frame.apply(np.array([-0.8, 0.4, 1.2]))
            return Lighting((PointLight(first, 0.5), PointLight(second, 0.25)), 0.25)

        compositor.render(color, lighting(0))  # compile and allocate before timing
        start = time.perf_counter()
        for i in range(frames):
            compositor.render(color, lighting(i))
        seconds = time.perf_counter() - start
    return [
        BenchRow(
            "composite",
            "render 640x480, 3 objects, 2 lights",
            frames / seconds,
            "frames/s",
            TARGET_FPS,
        )
    ]
