"""The live estimator service (``lightest serve``, ``python -m app.estimator``): replays a
recording, estimates its lights, publishes them over zenoh.

Every frame's lights come from the frame path of a
:class:`~lightest.pipeline.background.LiveEstimator` (the frame's intensities of the lights
where the solver last put them), the solver itself running in its own process on the newest
frame it can take, so that no frame waits for a refinement.

Per frame it puts ``lightest/<stream>/lights`` (JSON) and, if asked, ``.../frame`` (JPEG);
``.../camera`` and ``.../plane`` are put once at start. Queryables on camera, plane and lights
answer late joiners with the current value. Per-frame data uses ``CongestionControl.DROP``
so a slow or stuck client loses samples instead of slowing the loop. SIGINT and SIGTERM end
the loop between frames; the session is closed and :func:`serve` returns 0. At the end the
log says how late after its frame was due each frame's lights were put (realtime only).
"""

from __future__ import annotations

import contextlib
import json
import logging
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import zenoh

from lightest.pipeline import LIVE_BUDGET, EstimatorConfig, open_live, open_replay
from lightest.service.messages import (
    camera_message,
    frame_attachment,
    lights_message,
    plane_message,
    stream_keys,
)
from lightest.viz.rerun import RunLog

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Sequence

    from lightest.geometry import Plane
    from lightest.interfaces import LightEstimate, RGBDFrame
    from lightest.pipeline import Replay
    from lightest.service.messages import StreamKeys
    from lightest.viz.rerun import RerunSink

log = logging.getLogger(__name__)

#: The default zenoh configuration: peer, listening on loopback, no multicast scouting. It
#: is the services' (``app/``), which the wheel installs beside ``lightest``: found there as
#: a file, ``app`` is never imported.
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "app" / "zenoh-peer.json5"

JSON = zenoh.Encoding.APPLICATION_JSON
JPEG_QUALITY = 90


@dataclass(frozen=True)
class ServeOptions:
    """How the recording is replayed.

    ``reference_frames``/``reference``: as for ``lightest estimate`` (default: truth.json).
    ``frames``: the span replayed (reference frames inside it are skipped, as in estimate).
    ``realtime``: pace frames by their timestamps; else as fast as the estimator goes.
    ``loop``: replay forever, forgetting the tracks at each wrap. ``publish_frames``: also put
    JPEG color frames. ``wait_subscriber``: seconds to wait for a lights subscriber before the
    first frame (0: start at once). ``cache``: shadow-map cache folder. ``budget``: the
    background solver's refinement work per solved frame. ``rerun``: where to log the run
    for the rerun viewer (:mod:`lightest.viz.rerun`; None: nowhere).
    """

    reference_frames: tuple[int, int | None] | None = None
    reference: str | Path | None = None
    frames: tuple[int, int | None] | None = None
    realtime: bool = True
    loop: bool = False
    publish_frames: bool = False
    wait_subscriber: float = 0.0
    cache: Path | None = None
    budget: int = LIVE_BUDGET
    rerun: RerunSink | None = None


def load_config(
    path: Path | None = None, *, listen: Sequence[str] = (), connect: Sequence[str] = ()
) -> zenoh.Config:
    """The zenoh config of ``path`` (default :data:`DEFAULT_CONFIG`), endpoints replaced by
    ``listen``/``connect`` when given. Raises ``zenoh.ZError`` on a bad file or endpoint."""
    config = zenoh.Config.from_file(str(path or DEFAULT_CONFIG))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return config


def serve(
    conf: zenoh.Config,
    stream: str,
    recording: str | Path,
    *,
    options: ServeOptions | None = None,
) -> int:
    """Serve ``recording`` as ``stream`` until its end (or a signal, or forever with loop)."""
    options = options or ServeOptions()
    keys = stream_keys(stream)
    config = EstimatorConfig(cache_dir=options.cache).with_budget(options.budget)
    # From the start: a signal during the set-up ends the service once it is done.
    with (
        _stop_on_signals() as stop,
        open_replay(
            recording,
            frames=options.frames,
            reference_frames=options.reference_frames,
            reference=options.reference,
        ) as replay,
    ):
        scene = replay.scene
        plane = scene.geometry.plane
        intrinsics = replay.recording.color_intrinsics
        with (
            open_live(scene, intrinsics, config) as live,
            zenoh.open(conf) as session,
            _run_log(options.rerun, recording) as rerun,
        ):
            if rerun is not None:
                rerun.scene(live.estimator)
            channel = _Channel(
                session,
                keys,
                plane,
                camera=camera_message(stream, intrinsics),
                plane_message=plane_message(stream, plane),
            )
            if options.wait_subscriber > 0:
                channel.wait_subscriber(options.wait_subscriber, stop)
            channel.announce()
            count, late, frame_ms = 0, [], []
            for frame, due in _replay(replay, options, live.reset, stop):
                estimate = live.estimate(frame)
                channel.publish(estimate, frame if options.publish_frames else None)
                count += 1
                if not live.waited:
                    frame_ms.append(estimate.timing_ms["total"])
                if due is not None:
                    late.append(1e3 * (time.monotonic() - due))
                if rerun is not None:
                    rerun.frame(live.estimator, frame, estimate)
            channel.close()
    log.info("served %d frames on %s", count, keys.lights)
    if frame_ms:
        log.info(
            "a frame's lights took %.1f ms at the median, %.1f ms at p99 (but for the frames "
            "that waited for their lights: the first, and the first after each wrap)",
            np.median(frame_ms),
            np.percentile(frame_ms, 99),
        )
    if late:
        log.info(
            "lights put %.1f ms after their frame was due at the median, %.1f ms at p99",
            np.median(late),
            np.percentile(late, 99),
        )
    return 0


def _run_log(
    sink: RerunSink | None, recording: str | Path
) -> contextlib.AbstractContextManager[RunLog | None]:
    """The run's rerun log, or nothing without a ``sink``."""
    if sink is None:
        return contextlib.nullcontext()
    return RunLog(sink, name=f"lightest serve {Path(recording).name}")


class _Channel:
    """The zenoh side of one stream: publishers, the values queryables answer with."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: StreamKeys,
        plane: Plane,
        *,
        camera: dict[str, Any],
        plane_message: dict[str, Any],
    ) -> None:
        self.session, self.keys, self.plane = session, keys, plane
        self.stream = camera["stream"]
        drop = zenoh.CongestionControl.DROP
        self.lights = session.declare_publisher(
            keys.lights, encoding=JSON, congestion_control=drop, express=True
        )
        self.frames = session.declare_publisher(
            keys.frame, encoding=zenoh.Encoding.IMAGE_JPEG, congestion_control=drop
        )
        #: Current payload per key, replaced whole (so zenoh's threads may read it any time).
        self.latest = {
            keys.camera: json.dumps(camera, allow_nan=False).encode(),
            keys.plane: json.dumps(plane_message, allow_nan=False).encode(),
        }
        self.queryables = [
            session.declare_queryable(key, self._answer(key), complete=True)
            for key in (keys.camera, keys.plane, keys.lights)
        ]

    def _answer(self, key: str) -> Any:
        def reply(query: zenoh.Query) -> None:
            payload = self.latest.get(key)
            if payload is not None:
                query.reply(key, payload, encoding=JSON)

        return reply

    def wait_subscriber(self, seconds: float, stop: threading.Event) -> None:
        """Until a lights subscriber matches, ``seconds`` pass, or ``stop`` is set."""
        deadline = time.monotonic() + seconds
        # zenoh's stubs type matching_status as a bool; it is a MatchingStatus.
        while not self.lights.matching_status.matching:  # type: ignore[attr-defined]
            if stop.wait(0.005) or time.monotonic() > deadline:
                log.warning("no subscriber on %s after %.1f s: starting", self.keys.lights, seconds)
                return

    def announce(self) -> None:
        """Put camera and plane (they hold for the whole run)."""
        for key in (self.keys.camera, self.keys.plane):
            self.session.put(
                key,
                self.latest[key],
                encoding=JSON,
                congestion_control=zenoh.CongestionControl.DROP,
            )

    def publish(self, estimate: LightEstimate, frame: RGBDFrame | None) -> None:
        """Put the lights of ``estimate`` (then the JPEG of ``frame``, if given)."""
        message = lights_message(self.stream, estimate, self.plane, published_at=time.time())
        # Strict JSON, as every subscriber reads it (NaN would be refused there).
        payload = json.dumps(message, allow_nan=False).encode()
        self.latest[self.keys.lights] = payload
        self.lights.put(payload)
        if frame is None:
            return
        ok, jpeg = cv2.imencode(
            ".jpg", frame.color[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
        )
        if ok:
            self.frames.put(
                jpeg.tobytes(), attachment=frame_attachment(frame.index, frame.timestamp)
            )

    def close(self) -> None:
        for queryable in self.queryables:
            queryable.undeclare()
        self.lights.undeclare()
        self.frames.undeclare()


def _replay(
    replay: Replay,
    options: ServeOptions,
    reset: Callable[[], None],
    stop: threading.Event,
) -> Iterator[tuple[RGBDFrame, float | None]]:
    """The frames to estimate, until ``stop``, each with when it is due (``time.monotonic``;
    None if not realtime). Realtime, frames are paced by their timestamps from when the
    first one's estimate is done: its lights are found before the clock starts."""
    while True:
        started: tuple[float, float] | None = None
        for frame in replay.frames(depth=False):
            if stop.is_set():
                return
            due = None
            if options.realtime and started is not None:
                due = started[0] + frame.timestamp - started[1]
                if stop.wait(max(0.0, due - time.monotonic())):
                    return
            yield frame, due
            if options.realtime and started is None:
                started = (time.monotonic(), frame.timestamp)
        if not options.loop or stop.is_set():
            return
        reset()


@contextmanager
def _stop_on_signals() -> Iterator[threading.Event]:
    """An event SIGINT and SIGTERM set (instead of raising), old handlers restored after."""
    stop = threading.Event()

    def handler(signum: int, _frame: Any) -> None:
        log.info("%s: stopping", signal.Signals(signum).name)
        stop.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
