"""Every frame's lights at once: the solver in a child process, the frame path here.

A frame whose lights move or appear costs the solver tenths of a second on a CPU renderer,
which a live service cannot wait for. :class:`LiveEstimator` splits the work in two:

- the **frame path**, in the caller's process: the frame's ratio map and shading, and the
  intensities and colors of the lights where the solver last put them
  (:meth:`~lightest.solve.LightSolver.relight`), about 15 ms on two CPU cores;
- the **solver** (selection, refinement, the joint fit, tracking), in a child process with
  its own EGL context (:class:`BackgroundSolver`): it takes the newest frame whenever it is
  free and hands back that frame's lights, which the frame path uses from then on.

A light that moves keeps its old shadow for as long as the solver takes on the frame that
shows the move; a light that goes out has a share near 0 at once and is not reported.
Taking the newest frame when free (``lightest serve``), which frames the solver solves
depends on the timing; on a fixed schedule (``lightest estimate --lag``) it does not, and a
run repeats exactly.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import multiprocessing
import signal
import time
from typing import TYPE_CHECKING, Any, NamedTuple, NoReturn

from lightest.pipeline.estimator import EstimatorConfig, LightEstimator

if TYPE_CHECKING:
    from collections.abc import Iterator
    from multiprocessing.connection import Connection

    from lightest.interfaces import FrameRatios, Intrinsics, LightEstimate, RGBDFrame
    from lightest.pipeline.setup import SceneSetup
    from lightest.solve.state import TrackedLight

log = logging.getLogger(__name__)

#: The solver's refinement work per frame it solves, by default (see
#: :class:`~lightest.solve.BudgetConfig`): with a moving light at 30 frames/s on a 2-core
#: CPU renderer it solved every second or third frame, where running each refinement to its
#: end left the lights 5-20 frames behind.
LIVE_BUDGET = 6
#: Seconds between checks that the child is alive while waiting for it.
ALIVE_CHECK = 0.5
#: Seconds an idle child gets to exit before it is killed.
CLOSE_TIMEOUT = 5.0


class BackgroundError(RuntimeError):
    """The solver's process failed (its error, or that it died)."""


class Solved(NamedTuple):
    """The solver's answer for one ``frame``: its ``lights`` with their maps
    (:meth:`~lightest.solve.LightSolver.chosen`); ``epoch`` counts resets."""

    epoch: int
    frame: int
    lights: list[TrackedLight]


class BackgroundSolver:
    """A :class:`LightEstimator`'s solver in a child process, one frame at a time.

    :meth:`submit` hands it a frame's ratios when it is free; :meth:`poll` takes its answer
    when there is one, without waiting. The child builds its own estimator of ``scene`` (its
    shadow maps come from the cache the caller's estimator filled) and ignores SIGINT: the
    caller stops it (:meth:`close`), so a Ctrl-C ends both the same way.
    """

    def __init__(
        self, scene: SceneSetup, intrinsics: Intrinsics, config: EstimatorConfig | None = None
    ) -> None:
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(
            target=_serve_solver, args=(child,), name="lightest-solver", daemon=True
        )
        self._process.start()
        child.close()
        self._epoch = 0
        self.busy = False
        # The scene (megabytes) goes once the child runs: handed to a child that died while
        # it started (a main module without a __main__ guard), it would fill a pipe that
        # nothing reads, and the caller would wait for ever.
        self._receive()
        try:
            self._conn.send((scene, intrinsics, config or EstimatorConfig()))
        except BrokenPipeError:
            self._died()
        self._receive()  # the child's set-up is done (or its error raised here)

    def submit(
        self, ratios: FrameRatios, *, frame: int, timestamp: float, full: bool = False
    ) -> bool:
        """Hand the solver this frame if it is free; whether it took it. ``full``: it is
        waited for, and solved by the configuration's ``waited_solver``, refinements to
        their ends whatever the budget."""
        if self.busy:
            return False
        try:
            self._conn.send(("step", self._epoch, ratios, frame, timestamp, full))
        except BrokenPipeError:
            self._died()
        self.busy = True
        return True

    def poll(self, timeout: float | None = 0.0) -> Solved | None:
        """The answer to the frame submitted, if it is there within ``timeout`` seconds
        (None: however long it takes); None otherwise, or for a frame submitted before the
        last reset."""
        while self.busy and self._conn.poll(timeout):
            solved: Solved = self._receive()
            self.busy = False
            if solved.epoch == self._epoch:
                return solved
        return None

    def wait(self) -> Solved | None:
        """The answer to the frame submitted, however long it takes (None if nothing is
        submitted)."""
        return self.poll(timeout=None)

    def reset(self) -> None:
        """The solver forgets its lights (a cut); an answer in flight is dropped."""
        self._epoch += 1
        self._conn.send(("reset",))

    def close(self) -> None:
        """Stop the child: at once if it is idle, else it is killed (it keeps nothing that
        a refinement in flight would need)."""
        if self._process.is_alive():
            with contextlib.suppress(OSError):  # the child is going anyway
                self._conn.send(("stop",))
            self._process.join(0.0 if self.busy else CLOSE_TIMEOUT)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        self._conn.close()

    def _receive(self) -> Any:
        """What the child sent next (None once it runs, again once it is set up, then a
        :class:`Solved` a frame)."""
        # A child that dies before it took its end of the pipe leaves that end open (in the
        # resource sharer that hands it over), so its death is watched for: the pipe would
        # never end.
        while not self._conn.poll(ALIVE_CHECK):
            if not self._process.is_alive() and not self._conn.poll(0.0):
                self._died()
        try:
            kind, value = self._conn.recv()
        except EOFError:
            self._died()
        if kind == "error":
            raise BackgroundError(f"the solver process failed: {value}")
        return value

    def _died(self) -> NoReturn:
        self._process.join(CLOSE_TIMEOUT)
        code = self._process.exitcode
        raise BackgroundError(f"the solver process died (exit code {code})") from None

    def __enter__(self) -> BackgroundSolver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _serve_solver(conn: Connection) -> None:
    """The child: take the scene, then answer ``step`` requests with the solver's lights
    until ``stop``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn.send(("running", None))
    try:
        scene, intrinsics, config = conn.recv()
        with LightEstimator(scene, intrinsics, config=config) as estimator:
            solver = estimator.solver
            waited = solver
            if config.waited_solver is not None:
                waited = estimator.solver_of(config.waited_solver)
            conn.send(("ready", None))
            while (request := conn.recv())[0] != "stop":
                if request[0] == "reset":
                    solver.reset()
                    continue
                _, epoch, ratios, frame, timestamp, full = request
                if full:  # solved to the end, then tracked on from there
                    waited.state = solver.state
                    waited.step(ratios, frame=frame, timestamp=timestamp)
                    solver.state = waited.state
                else:
                    solver.step(ratios, frame=frame, timestamp=timestamp)
                conn.send(("solved", Solved(epoch, frame, solver.chosen())))
    except EOFError:  # the caller went away
        pass
    except Exception as err:  # reported to the caller, which raises it
        conn.send(("error", f"{type(err).__name__}: {err}"))


class LiveEstimator:
    """Each frame's estimate within the frame path's few milliseconds, the solver's work in
    a :class:`BackgroundSolver` (see the module's docstring).

    ``lag`` None (``lightest serve``): the solver takes the newest frame whenever it is
    free, and its lights are used as soon as they come, so which frames it solves depends on
    the timing. ``lag`` L (``lightest estimate --lag``): it takes every L-th frame, and its
    lights are used from L frames later on, waiting for them if need be, so a run is the
    same run to run and a frame's time says whether the solver kept up. Either way the
    first frame after the start or a :meth:`reset` waits for the solver, so that the lights
    are known from it on. Each estimate's ``timing_ms`` has ``ratio``, the frame path's
    stages and ``wait`` (handing the frame to the solver, and waiting for it).
    :attr:`solved_frame`: the frame whose solution the last estimate's lights come from;
    :attr:`waited`: whether the last estimate waited for the solver's whole solve.
    """

    def __init__(
        self, estimator: LightEstimator, background: BackgroundSolver, *, lag: int | None = None
    ) -> None:
        if lag is not None and lag < 1:
            msg = f"a lag of {lag} frames: it must be at least 1"
            raise ValueError(msg)
        self.estimator = estimator
        self.background = background
        self.lag = lag
        self._lights: list[TrackedLight] | None = None
        self._count = 0  # frames since the start or the last reset
        self.solved_frame = -1
        self.waited = False

    def estimate(self, frame: RGBDFrame) -> LightEstimate:
        start = time.perf_counter()
        ratios = self.estimator.sample_ratios(frame.color)
        ratio_ms = 1e3 * (time.perf_counter() - start)
        self.waited = self._lights is None
        if self.waited:  # the start, a reset: what is in flight, then its own
            self._take(self.background.wait())
            self._submit(ratios, frame, full=True)
            self._take(self.background.wait())
        elif self.lag is None:
            self._take(self.background.poll())
            self._submit(ratios, frame)
        elif (self._count - 1) % self.lag == 0:  # the frames 1, 1 + L, 1 + 2L, ...
            self._take(self.background.wait())
            self._submit(ratios, frame)
        self._count += 1
        wait_ms = 1e3 * (time.perf_counter() - start) - ratio_ms
        solver = self.estimator.solver
        estimate = solver.relight(
            ratios, self._lights or [], frame=frame.index, timestamp=frame.timestamp
        )
        timing = {"ratio": ratio_ms, "wait": wait_ms, **estimate.timing_ms}
        timing["total"] = 1e3 * (time.perf_counter() - start)
        return dataclasses.replace(estimate, timing_ms=timing)

    def reset(self) -> None:
        """Forget the lights (a cut in the recording): the next frame waits for the solver."""
        self.background.reset()
        self._lights = None
        self._count = 0
        self.solved_frame = -1

    def _submit(self, ratios: FrameRatios, frame: RGBDFrame, *, full: bool = False) -> None:
        self.background.submit(ratios, frame=frame.index, timestamp=frame.timestamp, full=full)

    def _take(self, solved: Solved | None) -> None:
        if solved is not None:
            self._lights = solved.lights
            self.solved_frame = solved.frame


@contextlib.contextmanager
def open_live(
    scene: SceneSetup,
    intrinsics: Intrinsics,
    config: EstimatorConfig | None = None,
    *,
    lag: int | None = None,
) -> Iterator[LiveEstimator]:
    """A :class:`LiveEstimator` of ``scene``: the frame path's estimator first, so that the
    solver's, in its process, reads the shadow maps this one computed from the cache; both
    closed on the way out."""
    with (
        LightEstimator(scene, intrinsics, config=config) as estimator,
        BackgroundSolver(scene, intrinsics, config) as background,
    ):
        yield LiveEstimator(estimator, background, lag=lag)
