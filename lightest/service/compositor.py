"""The live compositor (``lightest composite``, ``python -m app.compositor``): a zenoh client
of ``lightest serve`` that renders virtual objects.

It subscribes to ``lightest/<stream>/{camera,plane,lights,frame}`` (camera and plane are also
queried at start, and again while unknown, for a late join), pairs each JPEG frame with the
lights message of the same frame number, renders the composite (:mod:`lightest.composite`),
writes ``DIR/composite_NNNNN.png`` and publishes it as JPEG on ``lightest/<stream>/composite``.
Zenoh callbacks only queue the raw payloads; decoding and OpenGL run on the calling thread.
Every message is read by its JSON Schema (:mod:`lightest.service.schemas`) before it touches
any state; one that fails is dropped, with a warning per kind of message every few seconds.
A frame of another size than the camera's makes the camera unknown, so it is asked for again.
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
from lightest.recordings.codecs import ImageDecodeError, decode_image
from lightest.service.messages import (
    CAMERA_SCHEMA,
    LIGHTS_SCHEMA,
    PLANE_SCHEMA,
    frame_attachment,
)
from lightest.service.schemas import MessageError, read_frame_attachment, read_message
from lightest.service.serve import DEFAULT_CONFIG, load_config

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from pathlib import Path

    import numpy.typing as npt

    from lightest.composite import VirtualObject

log = logging.getLogger(__name__)

#: Largest accepted JPEG frame (bytes); larger ones are dropped.
MAX_FRAME_BYTES = 16 * 1024 * 1024
#: Frames and lights messages kept while waiting for their partner (oldest dropped first).
PENDING = 32
#: Seconds between queries for camera and plane while either is unknown, and least seconds
#: between two forgettings of the camera for frames of another size.
QUERY_PERIOD_S = 1.0
#: Seconds between two warnings about dropped messages of one kind.
WARNING_PERIOD_S = 5.0
#: JPEG quality of the published composite.
JPEG_QUALITY = 90

_JPEG_SOI = b"\xff\xd8"


@dataclass(frozen=True)
class Message:
    """A raw sample as the zenoh thread hands it over: topic name, payload, attachment."""

    topic: str
    payload: bytes
    attachment: bytes | None


def parse_camera(payload: bytes) -> Intrinsics:
    """Intrinsics of a ``lightest/camera/1`` message."""
    return Intrinsics.from_dict(read_message(payload, CAMERA_SCHEMA))


def parse_plane(payload: bytes) -> Extrinsics:
    """The plane -> camera transform of a ``lightest/plane/1`` message."""
    frame = read_message(payload, PLANE_SCHEMA)["plane_to_camera"]
    rotation = np.array(frame["rotation"], dtype=np.float64)
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-4):
        msg = "plane_to_camera.rotation is not a rotation"
        raise MessageError(msg)
    return Extrinsics(rotation, np.array(frame["translation"], dtype=np.float64))


def parse_lights(payload: bytes) -> tuple[int, Lighting]:
    """Frame number and lighting of a ``lightest/lights/1`` message."""
    data = read_message(payload, LIGHTS_SCHEMA)
    lights = tuple(
        PointLight(
            np.array(light["position"], dtype=np.float64),
            float(light["intensity"]),
            np.array(light["color"], dtype=np.float64),
        )
        for light in data["lights"]
    )
    ambient_color = np.array(data["ambient_color"], dtype=np.float64)
    # int(): JSON Schema counts 3.0 as an integer.
    return int(data["frame"]), Lighting(lights, float(data["ambient"]), ambient_color)


def parse_frame(message: Message) -> tuple[int, float, npt.NDArray[np.uint8]]:
    """Frame number, timestamp and (H, W, 3) RGB image of a ``frame`` message."""
    if len(message.payload) > MAX_FRAME_BYTES:
        msg = f"{len(message.payload)} bytes (more than {MAX_FRAME_BYTES})"
        raise MessageError(msg)
    meta = read_frame_attachment(message.attachment)
    if not message.payload.startswith(_JPEG_SOI):
        msg = "payload is not a JPEG image"
        raise MessageError(msg)
    try:
        bgr = decode_image(np.frombuffer(message.payload, dtype=np.uint8), cv2.IMREAD_COLOR)
    except ImageDecodeError as err:
        raise MessageError(str(err)) from err
    rgb = cast("npt.NDArray[np.uint8]", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return int(meta["frame"]), float(meta["timestamp"]), rgb


def zenoh_config(path: Path | None = None, *, connect: Sequence[str] = ()) -> zenoh.Config:
    """The zenoh config of ``path`` (such as the secure profile's compositor config), connected to
    ``connect`` when given; without ``path``, a peer listening on loopback only, no multicast
    scouting, connected to ``connect`` (by default where ``lightest serve`` listens by
    default). Raises ``zenoh.ZError`` on a bad file or endpoint."""
    if path is not None:
        return load_config(path, connect=connect)
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    else:
        serve_default = zenoh.Config.from_file(str(DEFAULT_CONFIG))
        config.insert_json5("connect/endpoints", serve_default.get_json("listen/endpoints"))
    return config


@dataclass
class _Drops:
    since: float
    count: int = 0
    reason: str = ""


class DropLog:
    """Warnings about dropped messages, at most one per kind (e.g. ``lightest/s/lights``)
    every ``period_s``: the first drop is logged at once, later ones as a count by
    :meth:`flush`, so a flood of junk costs a line every few seconds. Thread-safe."""

    def __init__(
        self, period_s: float = WARNING_PERIOD_S, *, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.period_s = period_s
        self.clock = clock
        self._kinds: dict[str, _Drops] = {}
        self._lock = threading.Lock()

    def drop(self, kind: str, reason: str) -> None:
        with self._lock:
            drops = self._kinds.get(kind)
            if drops is None:
                self._kinds[kind] = _Drops(self.clock())
                log.warning("dropped a %s message: %s", kind, reason)
            else:
                drops.count += 1
                drops.reason = reason

    def flush(self, *, final: bool = False) -> None:
        """Log the count of each kind whose period is over (of every kind if ``final``)."""
        with self._lock:
            now = self.clock()
            for kind, drops in list(self._kinds.items()):
                if not final and now - drops.since < self.period_s:
                    continue
                if drops.count:
                    log.warning(
                        "dropped %d %s messages in %.1f s: %s",
                        drops.count,
                        kind,
                        now - drops.since,
                        drops.reason,
                    )
                    self._kinds[kind] = _Drops(now)
                else:
                    del self._kinds[kind]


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
        #: Messages refused (they break their schema), and when the camera was last forgotten.
        self.rejected = DropLog()
        self.forgot_camera = -math.inf

    def handle(self, message: Message) -> None:
        """Apply one message; a bad one changes nothing and is counted in :attr:`rejected`."""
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
                self._check_size(frame, image)
                _keep(self.frames, frame, (timestamp, image))
                self._render(frame)
        except MessageError as err:
            self.rejected.drop(f"{self.prefix}/{message.topic}", str(err))

    def _check_size(self, frame: int, image: npt.NDArray[np.uint8]) -> None:
        """Forget a camera whose size ``image`` no longer has, so that it is asked for again
        (a frame of another size right after that is dropped instead)."""
        mismatch = self._mismatch(frame, image)
        if mismatch is None:
            return
        if time.monotonic() - self.forgot_camera < QUERY_PERIOD_S:
            raise MessageError(mismatch)
        log.warning("%s: asking for %s/camera again", mismatch, self.prefix)
        self.forgot_camera = time.monotonic()
        self._set_geometry(None, self.plane)

    def _mismatch(self, frame: int, image: npt.NDArray[np.uint8]) -> str | None:
        """Why ``image`` does not fit the known camera, None if it does (or none is known)."""
        if self.camera is None or image.shape[:2] == (self.camera.height, self.camera.width):
            return None
        (height, width), camera = image.shape[:2], self.camera
        return f"frame {frame} is {width}x{height}, not the camera's {camera.width}x{camera.height}"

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
        mismatch = self._mismatch(frame, image)  # kept while no camera was known
        if mismatch is not None:
            self.rejected.drop(f"{self.prefix}/frame", mismatch)
            return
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
    config: Path | None = None,
    connect: Sequence[str] = (),
    exposure: float = 1.0,
    stop: threading.Event | None = None,
) -> int:
    """Run until SIGINT/SIGTERM (or ``stop``) on the zenoh config of :func:`zenoh_config`;
    returns the number of composites written."""
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    out.mkdir(parents=True, exist_ok=True)
    inbox: queue.Queue[Message] = queue.Queue(maxsize=4 * PENDING)
    prefix = f"lightest/{stream}"
    behind = DropLog()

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
                behind.drop(f"{prefix}/{topic}", "the compositor is behind")

        return callback

    with zenoh.open(zenoh_config(config, connect=connect)) as session:
        live = LiveCompositor(session, stream, objects, out, exposure=exposure)
        subscribers = [
            session.declare_subscriber(f"{prefix}/{topic}", receive(topic))
            for topic in ("camera", "plane", "lights", "frame")
        ]
        last_query = -math.inf
        try:
            while not stop.is_set():
                for drops in (live.rejected, behind):
                    drops.flush()
                if (live.camera is None or live.plane is None) and (
                    time.monotonic() - last_query >= QUERY_PERIOD_S
                ):
                    last_query = time.monotonic()
                    for topic in ("camera", "plane"):
                        _query(session, f"{prefix}/{topic}", topic, live)
                try:
                    message = inbox.get(timeout=0.1)
                except queue.Empty:
                    continue
                live.handle(message)
        finally:
            for subscriber in subscribers:
                subscriber.undeclare()
            for drops in (live.rejected, behind):
                drops.flush(final=True)
            live.close()
    return live.written


def _query(session: zenoh.Session, key: str, topic: str, live: LiveCompositor) -> None:
    """Ask the queryable for ``key`` (a late join) and apply the answers like samples (not
    through the inbox, which only this thread empties)."""
    for reply in session.get(key, timeout=0.5):
        if reply.ok is not None:
            live.handle(Message(topic, reply.ok.payload.to_bytes(), None))
