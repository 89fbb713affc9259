"""The ``lightest web`` page in a real headless Chromium (WebGL on SwiftShader), fed by real
zenoh sessions on loopback: ``lightest serve`` and ``lightest web`` run as processes.

Skipped only where Chromium or chromedriver is missing (``make setup`` installs both).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import pytest
import zenoh

from lightest.bench.service import free_endpoint
from lightest.cli import main
from lightest.color import luminance, srgb_to_linear
from lightest.composite import Compositor, Lighting, load_scene
from lightest.geometry import Plane
from lightest.interfaces import Intrinsics, Light, LightEstimate
from lightest.pipeline import open_replay
from lightest.service.compositor import zenoh_config
from lightest.service.messages import (
    ambient_harmonics,
    camera_message,
    lights_message,
    plane_message,
)
from lightest.synth import load_truth
from lightest.web.browser import chromium, open_browser
from lightest.web.snapshot import served

if TYPE_CHECKING:
    from collections.abc import Iterator

    import numpy.typing as npt

pytestmark = pytest.mark.skipif(
    chromium() is None,
    reason="chromium and chromium-driver are not installed (make setup installs them)",
)

ALBEDO = 0.6
SCENE = {
    "objects": [{"shape": "box", "position": [0, 0], "size": [0.1] * 3, "albedo": [ALBEDO] * 3}]
}
#: A pixel is in a virtual shadow where its (linear) luminance is under this share of the
#: frame's: this scene's full shadow leaves its ambient, 0.3; JPEG q90 changes it by ~2%.
DARKER = 0.8
#: The issue's bound on the IoU of the shadow regions, page and lightest render.
MIN_IOU = 0.8
#: Mean |page - render| (8-bit sRGB) in the shadow both draw: three.js darkens the sRGB
#: picture by the 1/2.2 power of the linear ratio, which is off the sRGB curve by up to 4.9
#: levels at this scene's ambient (0.3), plus the JPEG frame's ~1 level and rounding.
SHADOW_LEVELS = 7.0
#: Object pixels, linear: the page's light probe gives a face the hemisphere's ambient
#: irradiance, ambient (1 + n_up) / 2, lightest render the whole ambient on every face, so
#: page - render lies in [-albedo x ambient, 0]; beyond, 8-bit rounding: a level each, at
#: most this much linear light (at the top of the sRGB curve).
LINEAR_SLACK = float(srgb_to_linear(1.0) - srgb_to_linear(253 / 255))


def _read(path: Path | bytes) -> npt.NDArray[np.float64]:
    data = path.read_bytes() if isinstance(path, Path) else path
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)[..., ::-1].astype(float)


@pytest.fixture
def scene(tmp_path: Path) -> Path:
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(SCENE))
    return path


def test_page_draws_the_last_frame_as_lightest_render(
    short_recording: Path, scene: Path, tmp_path: Path
) -> None:
    recording, cache = short_recording / "recording.db3", short_recording / "cache"
    frame = len(load_truth(short_recording).frames) - 1
    published: dict[int, list[Any]] = defaultdict(list)

    def record(sample: zenoh.Sample) -> None:
        message = json.loads(sample.payload.to_bytes())
        published[message["frame"]].append(message)

    with (
        served(recording, objects=scene, cache=cache) as stream,
        zenoh.open(zenoh_config(connect=[stream.endpoint])) as session,
    ):
        session.declare_subscriber(f"lightest/{stream.stream}/lights", record)
        deadline = time.monotonic() + 120
        while not published and time.monotonic() < deadline:  # the page opens after this
            time.sleep(0.05)
        with open_browser() as browser:
            browser.open(stream.url)
            state, picture = browser.capture(frame, timeout=120)
            errors = browser.errors()
    assert errors == []
    assert state["status"] == "live", state["message"]
    # The lights arrived: count, positions, intensities and colors as serve sent them.
    keys = ("id", "position_plane", "intensity", "color")
    drawn = [
        message
        for message in published[frame]
        if state["lights"] == [{key: light[key] for key in keys} for light in message["lights"]]
    ]
    assert drawn, (state["lights"], published[frame])
    assert len(state["lights"]) == len(load_truth(short_recording).lights)

    render = ["render", str(recording), "--objects", str(scene), "--out", str(tmp_path / "r")]
    assert (
        main([*render, "--frames", f"{frame}:{frame + 1}", "--cache", str(cache), "--quiet"]) == 0
    )
    reference = _read(tmp_path / "r" / f"composite_{frame:05d}.png")
    page = _read(picture)
    with open_replay(recording) as replay:
        color = next(f.color for f in replay.frames(depth=False) if f.index == frame)
        with Compositor(
            replay.recording.color_intrinsics,
            replay.scene.geometry.plane.frame,
            load_scene(scene),
        ) as compositor:
            silhouette = compositor.render(color, Lighting((), 1.0)).objects
    # The page's background is the JPEG serve sent; lightest render's is the frame itself.
    jpeg = cv2.imencode(".jpg", color[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes()
    background = _read(jpeg)
    assert page.shape == reference.shape
    assert np.abs(page - background)[~_grown(silhouette, 30)].mean() < 1.5

    outside = ~_grown(silhouette, 2)
    shadow_page = (luminance(page) < DARKER * luminance(background)) & outside
    shadow_render = (luminance(reference) < DARKER * luminance(color)) & outside
    both = shadow_page & shadow_render
    iou = both.sum() / (shadow_page | shadow_render).sum()
    print(f"shadow IoU {iou:.3f}; {shadow_render.sum()} px in lightest render's shadow")
    assert shadow_render.sum() > 100  # the box casts a shadow there
    assert iou >= MIN_IOU
    assert np.abs(page[both] - reference[both]).mean() <= SHADOW_LEVELS

    inside = ~_grown(~silhouette, 2)
    gap = srgb_to_linear(page[inside] / 255) - srgb_to_linear(reference[inside] / 255)
    print(f"object pixels, page - render (linear): {gap.min():.4f} to {gap.max():.4f}")
    assert gap.max() <= LINEAR_SLACK
    assert gap.min() >= -ALBEDO * drawn[0]["ambient"] - LINEAR_SLACK
    # Faces turned up get the whole ambient in both: about a third of this box's pixels.
    assert (np.abs(gap).max(axis=1) <= LINEAR_SLACK).mean() > 0.2


def _grown(mask: npt.NDArray[np.bool_], pixels: int) -> npt.NDArray[np.bool_]:
    kernel = np.ones((2 * pixels + 1, 2 * pixels + 1), np.uint8)
    return cv2.dilate(mask.astype(np.uint8), kernel) > 0


# -- bad input: the test is the stream's server --------------------------------------------------


CAMERA = Intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5)
#: The plane 1 m in front of the camera, facing it.
PLANE = Plane(np.array([0.0, 0.0, -1.0]), 1.0, np.zeros((1, 1), dtype=bool), [0.0, 0.0, 1.0])
AMBIENT_COLOR = np.array([1.0, 0.9, 0.8])


def _lights(frame: int) -> dict[str, Any]:
    """Serve's message of three lights over the plane (all but the strongest are in its
    harmonics too) and some ambient."""
    lights = tuple(
        Light(i, PLANE.frame.apply(np.array(offset)), share, np.array(color), 4000.0, 0.9)
        for i, (offset, share, color) in enumerate(
            [
                ([0.3, 0.0, 0.8], 0.4, [1.0, 0.9, 0.7]),
                ([-0.4, 0.2, 0.9], 0.2, [0.6, 0.8, 1.0]),
                ([0.1, -0.5, 0.7], 0.1, [1.0, 1.0, 1.0]),
            ]
        )
    )
    estimate = LightEstimate(frame, frame / 30, lights, 0.3, AMBIENT_COLOR)
    return lights_message("t", estimate, PLANE, published_at=time.time())


@pytest.fixture
def server() -> Iterator[tuple[zenoh.Session, str]]:
    endpoint = free_endpoint()
    config = zenoh.Config()
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(config) as session:
        yield session, endpoint


def _web(endpoint: str, port: int = 0) -> tuple[subprocess.Popen[str], str]:
    command = [sys.executable, "-m", "lightest", "web", "--stream", "t", "--connect", endpoint]
    process = subprocess.Popen(
        [*command, "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    line = process.stdout.readline()
    assert line.startswith("lightest web: "), process.stderr.read() if process.stderr else ""
    return process, line.removeprefix("lightest web: ").strip()


def _stop(process: subprocess.Popen[str]) -> None:
    process.terminate()
    _, err = process.communicate(timeout=20)
    assert process.returncode == 0, err
    assert "Traceback" not in err


def test_page_says_what_is_wrong_and_reconnects(server: tuple[zenoh.Session, str]) -> None:
    session, endpoint = server

    def put(topic: str, message: dict[str, Any]) -> None:
        session.put(f"lightest/t/{topic}", json.dumps(message).encode())

    web, url = _web(endpoint)
    try:
        with open_browser() as browser:
            browser.open(url)
            state = browser.wait_for(lambda s: s.get("status") == "waiting", "waiting")
            assert "stream 't' has not started" in state["message"]
            assert "lightest serve --stream t" in state["message"]

            put("camera", {**camera_message("t", CAMERA), "schema": "lightest/camera/2"})
            state = browser.wait_for(lambda s: s.get("status") == "schema", "a schema error")
            assert "lightest/t/camera sends schema lightest/camera/2" in state["message"]
            assert "this page reads lightest/camera/1" in state["message"]

            put("camera", camera_message("t", CAMERA))
            put("plane", plane_message("t", PLANE))
            put("lights", _lights(1))
            state = browser.wait_for(lambda s: s.get("status") == "noframes", "no frames")
            assert "--publish-frames" in state["message"]
            # The probe holds the ambient alone: the page took out the lights it draws.
            ambient = LightEstimate(1, 0.0, (), 0.3, AMBIENT_COLOR)
            expected = ambient_harmonics(ambient, PLANE).ravel()
            assert np.abs(np.array(state["ambientHarmonics"]) - expected).max() < 1e-9
            assert (
                np.abs(np.array(_lights(1)["ambient_spherical_harmonics"]) - expected).max() > 0.01
            )
            frame = cv2.imencode(".jpg", np.full((120, 160, 3), 128, np.uint8))[1].tobytes()
            attachment = json.dumps({"frame": 1, "timestamp": 1 / 30}).encode()
            session.put("lightest/t/frame", frame, attachment=attachment)
            state = browser.wait_for(lambda s: s.get("status") == "live", "live")
            assert (state["frame"], len(state["lights"])) == (1, 3)

            # The relay goes away: the page says so, and is whole again once it is back.
            port = int(url.rsplit(":", 1)[1].strip("/"))
            _stop(web)
            state = browser.wait_for(lambda s: s.get("status") == "disconnected", "lost")
            assert "lost the connection to lightest web" in state["message"]
            assert "reconnecting" in state["message"]
            answer = {
                "camera": camera_message("t", CAMERA),
                "plane": plane_message("t", PLANE),
                "lights": _lights(2),
            }
            queryables = [
                session.declare_queryable(
                    f"lightest/t/{key}",
                    lambda query, m=message: query.reply(query.key_expr, json.dumps(m).encode()),
                )
                for key, message in answer.items()
            ]
            web, _ = _web(endpoint, port)
            state = browser.wait_for(
                lambda s: s.get("status") == "noframes", "reconnected", timeout=60
            )
            attachment = json.dumps({"frame": 2, "timestamp": 0}).encode()
            session.put("lightest/t/frame", frame, attachment=attachment)
            browser.wait_for(lambda s: (s.get("status"), s.get("frame")) == ("live", 2), "frame 2")
            # Nothing more comes: the page says the stream stopped, and still shows frame 2.
            state = browser.wait_for(lambda s: s.get("status") == "stale", "stale", timeout=15)
            assert "has sent nothing for 5 s (last frame 2)" in state["message"]
            # Only the page's tries while the relay was away failed.
            assert [e for e in browser.errors() if "/events - " not in e] == []
            for queryable in queryables:
                queryable.undeclare()
    finally:
        if web.poll() is None:
            _stop(web)
