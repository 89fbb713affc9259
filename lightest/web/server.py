"""The relay of ``lightest web``: a zenoh client of one ``lightest serve`` stream that pushes
its messages to browser pages as Server-Sent Events, and the HTTP server of the page.

Server-Sent Events rather than WebSocket: the channel is one-way, the standard library's HTTP
server carries it (no dependency), and the browser's ``EventSource`` reconnects by itself
after the delay the relay names (``retry:``); since every new connection first gets the
current camera, plane, lights and frame, a page that reconnects is whole at once.

Events, in this order on every connection (docs/topics.md names the JSON messages):

- ``hello``: ``{"stream", "objects", "exposure"}``, the page's settings (``objects`` in the
  form of ``scene.json``'s);
- ``camera``, ``plane``, ``lights``: the zenoh payload as received (a page checks the
  ``schema``; the relay only bounds the size);
- ``frame``: ``{"frame", "timestamp", "jpeg"}``, the attachment's fields and the JPEG in
  base64, both checked (:func:`~lightest.service.compositor.parse_frame`'s limits).

Camera and plane are queried at start and then every second while either is unknown (a
late join, or a page opened before ``lightest serve`` starts); lights once at start. A page
that reads slowly loses the oldest lights and frames, never camera or plane.
"""

from __future__ import annotations

import base64
import dataclasses
import ipaddress
import json
import logging
import math
import re
import signal
import threading
import time
from collections import deque
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import TYPE_CHECKING, Any

import zenoh

from lightest.service.compositor import (
    MAX_FRAME_BYTES,
    QUERY_PERIOD_S,
    DropLog,
    zenoh_config,
)
from lightest.service.messages import stream_keys
from lightest.service.schemas import MAX_JSON_BYTES, MessageError, read_frame_attachment

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from importlib.resources.abc import Traversable
    from pathlib import Path

    from lightest.composite import VirtualObject

log = logging.getLogger(__name__)

#: Topics relayed, in the order a connection gets them.
TOPICS = ("hello", "camera", "plane", "lights", "frame")
#: Events kept per page while it reads, per topic (the oldest dropped first).
BACKLOG = {"hello": 1, "camera": 1, "plane": 1, "lights": 16, "frame": 2}
#: Milliseconds a page's EventSource waits before it reconnects.
RETRY_MS = 1000
#: Seconds between keep-alive comments on an idle connection (they also find closed ones).
KEEPALIVE_S = 10.0
#: The three.js files ``make setup`` puts in the package (tools/fetch_three.py).
THREE_FILES = ("three.module.js", "three.core.js", "LICENSE")

#: Signals that end :func:`run_web` (its handlers are put back after).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_JPEG_SOI = b"\xff\xd8"
_LINE_BREAK = re.compile(rb"\r\n|\r|\n")


class WebError(RuntimeError):
    """The page cannot be served (a file of it missing, the address taken); one line."""


def event(topic: str, data: bytes) -> bytes:
    """One Server-Sent Event: each line of ``data`` a ``data:`` field (the page gets the
    lines joined by ``\\n``, which JSON reads as whitespace)."""
    lines = b"".join(b"data: " + line + b"\n" for line in _LINE_BREAK.split(data))
    return b"event: " + topic.encode() + b"\n" + lines + b"\n"


def frame_event(payload: bytes, attachment: bytes | None) -> bytes:
    """The ``frame`` event of a JPEG sample; MessageError if it is not a bounded JPEG with a
    valid attachment."""
    if len(payload) > MAX_FRAME_BYTES:
        msg = f"{len(payload)} bytes (more than {MAX_FRAME_BYTES})"
        raise MessageError(msg)
    if not payload.startswith(_JPEG_SOI):
        msg = "payload is not a JPEG image"
        raise MessageError(msg)
    meta = read_frame_attachment(attachment)
    data = {
        "frame": int(meta["frame"]),
        "timestamp": float(meta["timestamp"]),
        "jpeg": base64.b64encode(payload).decode("ascii"),
    }
    return event("frame", json.dumps(data).encode())


class Page:
    """What one open page has still to read: a bounded queue per topic."""

    def __init__(self) -> None:
        self.pending = {topic: deque[bytes](maxlen=BACKLOG[topic]) for topic in TOPICS}

    def take(self) -> list[bytes]:
        """Everything pending, in :data:`TOPICS` order (lights before the frame they
        light, camera and plane before both)."""
        events = [item for topic in TOPICS for item in self.pending[topic]]
        for queue in self.pending.values():
            queue.clear()
        return events


class Relay:
    """The latest event per topic, and the pages it goes to. Thread-safe."""

    def __init__(self, hello: bytes) -> None:
        self._changed = threading.Condition()
        self._latest: dict[str, bytes] = {"hello": event("hello", hello)}
        self._pages: list[Page] = []
        self.closed = False

    def has(self, topic: str) -> bool:
        with self._changed:
            return topic in self._latest

    def put(self, topic: str, item: bytes) -> None:
        with self._changed:
            self._latest[topic] = item
            for page in self._pages:
                page.pending[topic].append(item)
            self._changed.notify_all()

    def open(self) -> Page:
        """A new page, which gets the latest of every topic first (a late join)."""
        page = Page()
        with self._changed:
            for topic, item in self._latest.items():
                page.pending[topic].append(item)
            self._pages.append(page)
        return page

    def wait(self, page: Page, timeout: float) -> list[bytes]:
        """The events pending for ``page`` once there are any (empty after ``timeout``
        seconds, or once the relay closes)."""
        with self._changed:
            self._changed.wait_for(
                lambda: self.closed or any(page.pending.values()), timeout=timeout
            )
            return [] if self.closed else page.take()

    def leave(self, page: Page) -> None:
        with self._changed:
            self._pages.remove(page)

    def close(self) -> None:
        with self._changed:
            self.closed = True
            self._changed.notify_all()


def load_assets(static: Traversable | None = None) -> dict[str, tuple[bytes, str]]:
    """URL path -> (body, content type) of the page, its script and three.js, from the
    package's ``static/`` folder (or ``static``); WebError naming the file when one is
    missing (three.js comes with ``make setup``)."""
    if static is None:
        static = resources.files("lightest.web").joinpath("static")
    files = {
        "/": ("index.html", "text/html; charset=utf-8"),
        "/page.js": ("page.js", "text/javascript; charset=utf-8"),
        **{
            f"/three/{name}": (
                f"three/{name}",
                "text/plain; charset=utf-8" if name == "LICENSE" else "text/javascript",
            )
            for name in THREE_FILES
        },
    }
    assets = {}
    for url, (name, content_type) in files.items():
        resource = static.joinpath(name)
        try:
            assets[url] = (resource.read_bytes(), content_type)
        except OSError as err:
            hint = " (make setup fetches three.js)" if name.startswith("three/") else ""
            msg = f"{resource} is missing{hint}: {err.strerror}"
            raise WebError(msg) from err
    return assets


class _Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(
        self, address: tuple[str, int], relay: Relay, assets: dict[str, tuple[bytes, str]]
    ) -> None:
        super().__init__(address, _Handler)
        self.relay = relay
        self.assets = assets
        #: On loopback, the Host names a page of this machine may use: another site's page
        #: whose name was made to resolve to 127.0.0.1 (DNS rebinding) gets nothing.
        port = self.server_address[1]
        self.hosts = (
            {f"{name}:{port}" for name in ("127.0.0.1", "localhost", "[::1]")}
            if _is_loopback(address[0])
            else None
        )


class _Handler(BaseHTTPRequestHandler):
    server: _Server

    def do_GET(self) -> None:
        hosts = self.server.hosts
        if hosts is not None and self.headers.get("Host", "").lower() not in hosts:
            self.send_error(HTTPStatus.FORBIDDEN, "this page is for this machine's browsers")
            return
        path = self.path.split("?", 1)[0]
        if path == "/events":
            self._events()
            return
        asset = self.server.assets.get(path)
        if asset is None:
            self.send_error(HTTPStatus.NOT_FOUND)
            return
        body, content_type = asset
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        # three.js is pinned: the browser may keep it; the page and its script it may not.
        cache = "max-age=86400" if path.startswith("/three/") else "no-store"
        self.send_header("Cache-Control", cache)
        self.end_headers()
        self.wfile.write(body)

    def _events(self) -> None:
        relay = self.server.relay
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        page = relay.open()
        try:
            self.wfile.write(f"retry: {RETRY_MS}\n\n".encode())
            while not relay.closed:
                events = relay.wait(page, KEEPALIVE_S)
                self.wfile.write(b"".join(events) or b": keep-alive\n\n")
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            log.debug("a page closed its connection")
        finally:
            relay.leave(page)

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("%s %s", self.address_string(), format % args)


def hello(stream: str, objects: Sequence[VirtualObject], exposure: float) -> bytes:
    """The ``hello`` event's data: the page's stream, objects and exposure."""
    scene = [dataclasses.asdict(obj) for obj in objects]
    return json.dumps({"stream": stream, "objects": scene, "exposure": exposure}).encode()


def run_web(
    stream: str,
    objects: Sequence[VirtualObject],
    *,
    exposure: float = 1.0,
    host: str = "127.0.0.1",
    port: int = 8765,
    config: Path | None = None,
    connect: Sequence[str] = (),
    stop: threading.Event | None = None,
    ready: Callable[[str], None] | None = None,
) -> None:
    """Serve the page of ``stream`` on ``host:port`` until SIGINT/SIGTERM (or ``stop``);
    ``ready`` gets the page's URL once it is served. Raises WebError if a file of the page
    is missing or the address cannot be served on, ``zenoh.ZError`` on a bad zenoh config."""
    keys = stream_keys(stream)
    assets = load_assets()
    stop = stop or threading.Event()
    relay = Relay(hello(stream, objects, exposure))
    rejected = DropLog()

    def relay_json(topic: str) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            if len(payload) > MAX_JSON_BYTES:
                reason = f"{len(payload)} bytes (more than {MAX_JSON_BYTES})"
                rejected.drop(getattr(keys, topic), reason)
                return
            relay.put(topic, event(topic, payload))

        return callback

    def relay_frame(sample: zenoh.Sample) -> None:
        attachment = sample.attachment
        try:
            item = frame_event(
                sample.payload.to_bytes(), None if attachment is None else attachment.to_bytes()
            )
        except MessageError as err:
            rejected.drop(keys.frame, str(err))
            return
        relay.put("frame", item)

    try:  # before zenoh: a taken port is known at once
        httpd = _Server((host, port), relay, assets)
    except OSError as err:
        msg = f"cannot serve on {_url_host(host)}:{port}: {err.strerror or err}"
        raise WebError(msg) from err
    with httpd, zenoh.open(zenoh_config(config, connect=connect)) as session:
        handlers = {topic: relay_json(topic) for topic in ("camera", "plane", "lights")}
        handlers["frame"] = relay_frame
        subscribers = [
            session.declare_subscriber(getattr(keys, topic), handler)
            for topic, handler in handlers.items()
        ]
        serving = threading.Thread(target=httpd.serve_forever, name="lightest-web", daemon=True)
        serving.start()
        url = f"http://{_url_host(host)}:{httpd.server_address[1]}/"
        log.info("serving %s for stream %s", url, stream)
        if ready is not None:
            ready(url)
        last_query = -math.inf
        previous = {}
        if threading.current_thread() is threading.main_thread():
            previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in STOP_SIGNALS}
        try:
            _query(session, keys.lights, handlers["lights"])
            while not stop.wait(0.1):
                rejected.flush()
                unknown = [topic for topic in ("camera", "plane") if not relay.has(topic)]
                if unknown and time.monotonic() - last_query >= QUERY_PERIOD_S:
                    last_query = time.monotonic()
                    for topic in unknown:
                        _query(session, getattr(keys, topic), handlers[topic])
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            relay.close()
            httpd.shutdown()
            for subscriber in subscribers:
                subscriber.undeclare()
            rejected.flush(final=True)


def _is_loopback(host: str) -> bool:
    try:
        return host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:  # a name other than localhost
        return False


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def _query(session: zenoh.Session, key: str, handler: Callable[[Any], None]) -> None:
    """Ask the queryable of ``key`` and relay its answers like samples."""
    for reply in session.get(key, timeout=0.5):
        if reply.ok is not None:
            handler(reply.ok)
