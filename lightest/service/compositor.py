"""The live compositor (``lightest composite``, ``python -m app.compositor``): a zenoh client
of ``lightest serve`` that renders virtual objects.

It subscribes to ``lightest/<stream>/{camera,plane,lights,frame}`` (camera and plane are also
queried at start, and again while unknown, for a late join), pairs each JPEG frame with the
lights message of the same frame number, renders the composite (:mod:`lightest.composite`),
writes ``DIR/composite_NNNNN.png`` and publishes it as JPEG on ``lightest/<stream>/composite``.
Zenoh callbacks only queue the raw payloads; decoding and OpenGL run on the calling thread.
Malformed or oversized messages are logged and dropped.
"""

from __future__ import annotations

import json
import logging
import math
import queue
import signal
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import cv2
import numpy as np
import zenoh

from lightest.composite import Compositor, Lighting, PointLight
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.ratio import save_png
from lightest.service.messages import frame_attachment

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    import numpy.typing as npt

    from lightest.composite import VirtualObject

log = logging.getLogger(__name__)

#: Largest accepted JSON message and JPEG frame (bytes); larger ones are dropped.
MAX_JSON_BYTES = 256 * 1024
MAX_FRAME_BYTES = 16 * 1024 * 1024
#: Frames and lights messages kept while waiting for their partner (oldest dropped first).
PENDING = 32
#: Seconds between queries for camera and plane while either is unknown.
QUERY_PERIOD_S = 1.0
#: JPEG quality of the published composite.
JPEG_QUALITY = 90


class MessageError(ValueError):
    """A message that does not follow the contract (the warning says why)."""


@dataclass(frozen=True)
class Message:
    """A raw sample as the zenoh thread hands it over: topic name, payload, attachment."""

    topic: str
    payload: bytes
    attachment: bytes | None


def _vector(value: Any, count: int, what: str) -> npt.NDArray[np.float64]:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (count,) or not np.isfinite(array).all():
        msg = f"{what} must be {count} finite numbers"
        raise MessageError(msg)
    return array


def _json(payload: bytes, schema: str) -> dict[str, Any]:
    if len(payload) > MAX_JSON_BYTES:
        msg = f"{len(payload)} bytes (more than {MAX_JSON_BYTES})"
        raise MessageError(msg)
    try:
        data = json.loads(payload)
    except ValueError as err:
        msg = f"not JSON ({err})"
        raise MessageError(msg) from err
    if not isinstance(data, dict) or data.get("schema") != schema:
        msg = f"not a {schema} message"
        raise MessageError(msg)
    return data


def parse_camera(payload: bytes) -> Intrinsics:
    """Intrinsics of a ``lightest/camera/1`` message."""
    data = _json(payload, "lightest/camera/1")
    try:
        intrinsics = Intrinsics.from_dict(data)
    except (KeyError, TypeError, ValueError) as err:
        msg = f"bad camera fields ({err!r})"
        raise MessageError(msg) from err
    if not (0 < intrinsics.width <= 8192 and 0 < intrinsics.height <= 8192):
        msg = f"image size {intrinsics.width}x{intrinsics.height} out of range"
        raise MessageError(msg)
    return intrinsics


def parse_plane(payload: bytes) -> Extrinsics:
    """The plane -> camera transform of a ``lightest/plane/1`` message."""
    data = _json(payload, "lightest/plane/1")
    try:
        frame = data["plane_to_camera"]
        rotation = np.asarray(frame["rotation"], dtype=np.float64)
        translation = _vector(frame["translation"], 3, "plane_to_camera.translation")
    except (KeyError, TypeError, ValueError) as err:
        msg = f"bad plane fields ({err!r})"
        raise MessageError(msg) from err
    if rotation.shape != (3, 3) or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-4):
        msg = "plane_to_camera.rotation is not a 3x3 rotation"
        raise MessageError(msg)
    return Extrinsics(rotation, translation)


def parse_lights(payload: bytes) -> tuple[int, Lighting]:
    """Frame number and lighting of a ``lightest/lights/1`` message."""
    data = _json(payload, "lightest/lights/1")
    try:
        frame = data["frame"]
        ambient = float(data["ambient"])
        ambient_color = _vector(data.get("ambient_color", [1, 1, 1]), 3, "ambient_color")
        lights = tuple(
            PointLight(
                _vector(light["position"], 3, "position"),
                float(light["intensity"]),
                _vector(light.get("color", [1, 1, 1]), 3, "color"),
            )
            for light in data["lights"]
        )
    except (KeyError, TypeError, ValueError) as err:
        msg = f"bad lights fields ({err!r})"
        raise MessageError(msg) from err
    if not isinstance(frame, int) or isinstance(frame, bool) or frame < 0:
        msg = "frame must be a non-negative integer"
        raise MessageError(msg)
    if not all(math.isfinite(x) for x in (ambient, *(light.intensity for light in lights))):
        msg = "ambient and intensities must be finite"
        raise MessageError(msg)
    return frame, Lighting(lights, ambient, ambient_color)


def parse_frame(message: Message) -> tuple[int, float, npt.NDArray[np.uint8]]:
    """Frame number, timestamp and (H, W, 3) RGB image of a ``frame`` message."""
    if len(message.payload) > MAX_FRAME_BYTES:
        msg = f"{len(message.payload)} bytes (more than {MAX_FRAME_BYTES})"
        raise MessageError(msg)
    try:
        meta = json.loads(message.attachment or b"")
        frame, timestamp = meta["frame"], float(meta["timestamp"])
    except (ValueError, TypeError, KeyError) as err:
        msg = f"bad attachment ({err!r})"
        raise MessageError(msg) from err
    if not isinstance(frame, int) or isinstance(frame, bool) or frame < 0:
        msg = "attachment frame must be a non-negative integer"
        raise MessageError(msg)
    bgr = cv2.imdecode(np.frombuffer(message.payload, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        msg = "payload is not a JPEG image"
        raise MessageError(msg)
    return frame, timestamp, cast("npt.NDArray[np.uint8]", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def zenoh_config(connect: Sequence[str]) -> zenoh.Config:
    """Peer on loopback; explicit endpoints (then no multicast scouting) when given."""
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
        config.insert_json5("scouting/multicast/enabled", "false")
    return config


class LiveCompositor:
    """Pairs frames with lights and renders them; fed by :meth:`handle`, one thread only."""

    def __init__(
        self,
        session: zenoh.Session,
        stream: str,
        objects: Sequence[VirtualObject],
        out: Path,
        *,
        exposure: float = 1.0,
    ) -> None:
        self.session = session
        self.prefix = f"lightest/{stream}"
        self.objects = tuple(objects)
        self.out = out
        self.exposure = exposure
        self.camera: Intrinsics | None = None
        self.plane: Extrinsics | None = None
        self.compositor: Compositor | None = None
        self.frames: OrderedDict[int, tuple[float, npt.NDArray[np.uint8]]] = OrderedDict()
        self.lights: OrderedDict[int, Lighting] = OrderedDict()
        self.written = 0

    def handle(self, message: Message) -> None:
        """Apply one message; a bad one is logged as a warning and changes nothing."""
        try:
            if message.topic == "camera":
                self._set_geometry(parse_camera(message.payload), self.plane)
            elif message.topic == "plane":
                self._set_geometry(self.camera, parse_plane(message.payload))
            elif message.topic == "lights":
                frame, lighting = parse_lights(message.payload)
                _keep(self.lights, frame, lighting)
                self._render(frame)
            else:
                frame, timestamp, image = parse_frame(message)
                _keep(self.frames, frame, (timestamp, image))
                self._render(frame)
        except MessageError as err:
            log.warning("ignored %s/%s message: %s", self.prefix, message.topic, err)

    def _set_geometry(self, camera: Intrinsics | None, plane: Extrinsics | None) -> None:
        if camera == self.camera and plane == self.plane:
            return
        self.camera, self.plane = camera, plane
        if self.compositor is not None:
            self.compositor.close()
            self.compositor = None
        if camera is not None and plane is not None:
            self.compositor = Compositor(camera, plane, self.objects, exposure=self.exposure)
            for frame in list(self.frames):
                self._render(frame)

    def _render(self, frame: int) -> None:
        if self.compositor is None or frame not in self.frames or frame not in self.lights:
            return
        timestamp, image = self.frames.pop(frame)
        lighting = self.lights.pop(frame)
        intr = self.compositor.intrinsics
        if image.shape[:2] != (intr.height, intr.width):
            msg = f"frame {frame} is {image.shape[1]}x{image.shape[0]}, not the camera's size"
            raise MessageError(msg)
        picture = self.compositor.render(image, lighting).image
        save_png(self.out / f"composite_{frame:05d}.png", picture)
        ok, jpeg = cv2.imencode(
            ".jpg",
            cv2.cvtColor(picture, cv2.COLOR_RGB2BGR),
            [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY],
        )
        if ok:
            self.session.put(
                f"{self.prefix}/composite",
                jpeg.tobytes(),
                encoding=zenoh.Encoding.IMAGE_JPEG,
                attachment=frame_attachment(frame, timestamp),
            )
        self.written += 1

    def close(self) -> None:
        if self.compositor is not None:
            self.compositor.close()
            self.compositor = None


def _keep(store: OrderedDict[int, Any], key: int, value: Any) -> None:
    store[key] = value
    while len(store) > PENDING:
        store.popitem(last=False)


def run_compositor(
    stream: str,
    objects: Sequence[VirtualObject],
    out: Path,
    *,
    connect: Sequence[str] = (),
    exposure: float = 1.0,
    stop: threading.Event | None = None,
) -> int:
    """Run until SIGINT/SIGTERM (or ``stop``); returns the number of composites written."""
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    out.mkdir(parents=True, exist_ok=True)
    inbox: queue.Queue[Message] = queue.Queue(maxsize=4 * PENDING)
    prefix = f"lightest/{stream}"

    def receive(topic: str) -> Any:
        def callback(sample: zenoh.Sample) -> None:
            attachment = sample.attachment
            message = Message(
                topic,
                sample.payload.to_bytes(),
                None if attachment is None else attachment.to_bytes(),
            )
            try:
                inbox.put_nowait(message)
            except queue.Full:  # never block zenoh: drop when rendering falls behind
                log.warning("dropped a %s/%s message: the compositor is behind", prefix, topic)

        return callback

    with zenoh.open(zenoh_config(connect)) as session:
        live = LiveCompositor(session, stream, objects, out, exposure=exposure)
        subscribers = [
            session.declare_subscriber(f"{prefix}/{topic}", receive(topic))
            for topic in ("camera", "plane", "lights", "frame")
        ]
        last_query = -math.inf
        try:
            while not stop.is_set():
                if (live.camera is None or live.plane is None) and (
                    time.monotonic() - last_query >= QUERY_PERIOD_S
                ):
                    last_query = time.monotonic()
                    for topic in ("camera", "plane"):
                        _query(session, f"{prefix}/{topic}", topic, inbox)
                try:
                    message = inbox.get(timeout=0.1)
                except queue.Empty:
                    continue
                live.handle(message)
        finally:
            for subscriber in subscribers:
                subscriber.undeclare()
            live.close()
    return live.written


def _query(session: zenoh.Session, key: str, topic: str, inbox: queue.Queue[Message]) -> None:
    """Ask the queryable for ``key`` (a late join) and queue the answer like a sample."""
    for reply in session.get(key, timeout=0.5):
        if reply.ok is not None:
            inbox.put(Message(topic, reply.ok.payload.to_bytes(), None))
