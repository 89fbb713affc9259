"""Every frame's lights at once: the solver in a child process, the frame path here.

A frame whose lights move or appear costs the solver tenths of a second on a CPU renderer,
which a live service cannot wait for. :class:`LiveEstimator` splits the work in two:

- the **frame path**, in the caller's process: the frame's ratio map and shading, and the
  intensities and colors of the lights where the solver last put them
  (:meth:`~lightest.solve.LightSolver.relight`), about 13 ms on two CPU cores;
- the **solver** (selection, refinement, the joint fit, tracking), in a child process with
  its own EGL context (:class:`BackgroundSolver`): it takes the newest frame whenever it is
  free and hands back that frame's lights, which the frame path uses from then on.

A light that moves keeps its old shadow for as long as the solver takes on the frame that
shows the move, but not its old position: one moving steadily is carried on at its velocity
(:mod:`lightest.solve.predict`), and across the ray it goes where the frame's own shadow
edges put it (:mod:`lightest.solve.follow`: the solver's process builds each map's edges);
one that jumped is found in its new direction in the frame of the jump, from where that
frame darkened since the last (:mod:`lightest.solve.discover`), placed on its new
shadow's edges (:func:`~lightest.solve.follow.placed`), at the distance along its ray that
the frame's shading puts it (:func:`~lightest.solve.discover.shading_distance`). A light
that goes out has a share near 0 at once and is not reported; one that comes back on after
the answers dropped it is reported in the frame it comes on, where it was and with its id,
as its own shadow is where that frame darkened.
Taking the newest frame when free (``lightest serve``), which frames the solver solves
depends on the timing; on a fixed schedule (``lightest estimate --lag``) it does not, and a
run repeats exactly.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import logging
import multiprocessing
import signal
import time
from typing import TYPE_CHECKING, Any, NamedTuple, NoReturn, TypeVar

import numpy as np

from lightest.pipeline.estimator import EstimatorConfig, LightEstimator
from lightest.solve.align import at_distance
from lightest.solve.discover import DiscoverConfig, shading_distance
from lightest.solve.follow import (
    Edges,
    FollowConfig,
    Placement,
    Resteps,
    answer_edges,
    follow,
    placed,
)
from lightest.solve.predict import (
    Answer,
    PredictConfig,
    predicted,
    recent,
    steady,
    still,
    velocities,
)
from lightest.solve.state import TrackedLight

if TYPE_CHECKING:
    from collections.abc import Iterator
    from multiprocessing.connection import Connection

    import numpy.typing as npt

    from lightest.interfaces import FrameRatios, Intrinsics, LightEstimate, RGBDFrame
    from lightest.pipeline.setup import SceneSetup
    from lightest.solve.align import EdgeModel
    from lightest.solve.discover import Discovery

log = logging.getLogger(__name__)

T = TypeVar("T")

#: The solver's refinement work per frame it solves, by default (see
#: :class:`~lightest.solve.BudgetConfig`): with a moving light at 30 frames/s on a 2-core
#: CPU renderer it solved every second or third frame, where running each refinement to its
#: end left the lights 5-20 frames behind.
LIVE_BUDGET = 6
#: Milliseconds into a ``serve`` frame by which its optional refinements end (a re-step of
#: a light's edges, a jump's placement on its edges, its shading's distance; one that
#: would not is not started, :class:`~lightest.solve.follow.Resteps`): the frame's budget
#: of 33 ms less its intensities after them (3-5 ms on a 2-core CPU renderer).
REFINED_BY_MS = 28.0
#: Seconds a jump's shading distance takes on a 2-core CPU renderer (its fit and its map
#: rendered there; 3 ms at the median, 5-6 at p90): what it asks of a frame's deadline.
SHADING_DISTANCE_S = 0.004
#: Fewest changes of a still light's edges' bias between answers that tell its edges' noise
#: (one or two may be a move the answers had not seen).
MIN_NOISE_ANSWERS = 3
#: Seconds between checks that the child is alive while waiting for it.
ALIVE_CHECK = 0.5
#: Seconds an idle child gets to exit before it is killed.
CLOSE_TIMEOUT = 5.0


class BackgroundError(RuntimeError):
    """The solver's process failed (its error, or that it died)."""


class Solved(NamedTuple):
    """The solver's answer for one ``frame`` taken at ``timestamp``: its ``lights`` with
    their maps (:meth:`~lightest.solve.LightSolver.chosen`) and their shadow ``edges`` by
    id (:func:`~lightest.solve.follow.answer_edges`); ``epoch`` counts resets."""

    epoch: int
    frame: int
    timestamp: float
    lights: list[TrackedLight]
    edges: dict[int, Edges]


class _Sent(NamedTuple):
    """A :class:`Solved` as the child sends it: each light's id, position and fitted
    position; by id, the maps and edge models the caller does not hold yet, and every
    light's edge bias. A map is a quarter of a megabyte and an edge model a fifth, and
    most answers move few lights: sent whole, they took the frame path's handing over from
    0.8 to 1.2 ms a frame at the median (101-1, 201-1)."""

    epoch: int
    frame: int
    timestamp: float
    lights: list[tuple[int, npt.NDArray[np.float64], npt.NDArray[np.float64]]]
    maps: dict[int, npt.NDArray[np.float32]]
    models: dict[int, EdgeModel]
    biases: dict[int, npt.NDArray[np.float64] | None]


def _sent(solved: Solved, held: dict[int, tuple[bytes, bytes]]) -> _Sent:
    """``solved`` without what the caller holds of its lights: ``held``, by id, the
    position of the map and of the edge model it holds (the last answer's), updated here."""
    maps, models, holds = {}, {}, {}
    for light in solved.lights:
        edges = solved.edges.get(light.id)
        holds[light.id] = (
            light.fitted.tobytes(),
            b"" if edges is None else edges.model.position.tobytes(),
        )
        map_held, model_held = held.get(light.id, (b"", b""))
        if holds[light.id][0] != map_held:
            maps[light.id] = light.visibility
        if edges is not None and holds[light.id][1] != model_held:
            models[light.id] = edges.model
    held.clear()
    held.update(holds)
    lights = [(x.id, x.position, x.fitted) for x in solved.lights]
    biases = {light_id: edges.bias for light_id, edges in solved.edges.items()}
    return _Sent(solved.epoch, solved.frame, solved.timestamp, lights, maps, models, biases)


class _Held:
    """The caller's side of :func:`_sent`: the last answer's maps and edge models by id,
    which the next answer leaves out."""

    def __init__(self) -> None:
        self.maps: dict[int, npt.NDArray[np.float32]] = {}
        self.models: dict[int, EdgeModel] = {}

    def solved(self, sent: _Sent) -> Solved:
        """The :class:`Solved` that ``sent`` is, with what it left out."""
        self.maps = {i: _fresh(sent.maps, self.maps, i) for i, _, _ in sent.lights}
        self.models = {i: _fresh(sent.models, self.models, i) for i in sent.biases}
        lights = [TrackedLight(i, at, fitted, self.maps[i]) for i, at, fitted in sent.lights]
        edges = {i: Edges(self.models[i], bias) for i, bias in sent.biases.items()}
        return Solved(sent.epoch, sent.frame, sent.timestamp, lights, edges)


def _fresh(sent: dict[int, T], held: dict[int, T], light_id: int) -> T:
    """The light's part that came with the answer, else the one held from before."""
    return sent[light_id] if light_id in sent else held[light_id]


class BackgroundSolver:
    """A :class:`LightEstimator`'s solver in a child process, one frame at a time.

    :meth:`submit` hands it a frame's ratios when it is free; :meth:`poll` takes its answer
    when there is one, without waiting. The child builds its own estimator of ``scene`` (its
    shadow maps come from the cache the caller's estimator filled) and ignores SIGINT: the
    caller stops it (:meth:`close`), so a Ctrl-C ends both the same way.
    """

    def __init__(
        self,
        scene: SceneSetup,
        intrinsics: Intrinsics,
        config: EstimatorConfig | None = None,
        follow: FollowConfig | None = None,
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
        self._held = _Held()
        # The scene (megabytes) goes once the child runs: handed to a child that died while
        # it started (a main module without a __main__ guard), it would fill a pipe that
        # nothing reads, and the caller would wait for ever.
        self._receive()
        try:
            self._conn.send(
                (scene, intrinsics, config or EstimatorConfig(), follow or FollowConfig())
            )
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
        self._alive()
        # The answer is lights and edges; the frame's colors are the frame path's to fit,
        # and without them the message is 0.4 of the size and the child fits no colors.
        grey = ratios._replace(shading_rgb=None, delta_rgb=None)
        try:
            self._conn.send(("step", self._epoch, grey, frame, timestamp, full))
        except BrokenPipeError:
            self._died()
        self.busy = True
        return True

    def poll(self, timeout: float | None = 0.0) -> Solved | None:
        """The answer to the frame submitted, if it is there within ``timeout`` seconds
        (None: however long it takes); None otherwise, or for a frame submitted before the
        last reset."""
        while self.busy and self._conn.poll(timeout):
            sent: _Sent = self._receive()
            self.busy = False
            if sent.epoch == self._epoch:
                return self._held.solved(sent)
        if self.busy:
            self._alive()
        return None

    def wait(self) -> Solved | None:
        """The answer to the frame submitted, however long it takes (None if nothing is
        submitted)."""
        return self.poll(timeout=None)

    def reset(self) -> None:
        """The solver forgets its lights (a cut); an answer in flight is dropped."""
        self._epoch += 1
        self._held = _Held()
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
        except (EOFError, ConnectionResetError):  # it died (with a frame unread: reset)
            self._died()
        if kind == "error":
            raise BackgroundError(f"the solver process failed: {value}")
        return value

    def _alive(self) -> None:
        """Raise if the child died: a frame small enough for the pipe's buffer is sent
        without an error to a child that is gone, and its answer never comes."""
        if not self._process.is_alive():
            self._died()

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
        scene, intrinsics, config, follow = conn.recv()
        with LightEstimator(scene, intrinsics, config=config) as estimator, _set_up_frozen():
            solver = estimator.solver
            built: dict[int, EdgeModel] = {}  # the lights' edge models, by id
            held: dict[int, tuple[bytes, bytes]] = {}  # what the caller holds of them
            waited = solver
            if config.waited_solver is not None:
                waited = estimator.solver_of(config.waited_solver)
            conn.send(("ready", None))
            while (request := conn.recv())[0] != "stop":
                if request[0] == "reset":
                    solver.reset()
                    held.clear()
                    continue
                _, epoch, ratios, frame, timestamp, full = request
                if full:  # solved to the end, then tracked on from there
                    waited.state = solver.state
                    waited.step(ratios, frame=frame, timestamp=timestamp)
                    solver.state = waited.state
                else:
                    solver.step(ratios, frame=frame, timestamp=timestamp)
                lights = solver.chosen()
                edges = answer_edges(solver, lights, ratios.delta, built, follow)
                solved = Solved(epoch, frame, timestamp, lights, edges)
                conn.send(("solved", _sent(solved, held)))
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
    are known from it on. A light that moved steadily over the solver's last three answers
    is reported where its velocity carries it by the frame's time (``predict``,
    :mod:`lightest.solve.predict`): the answer is some frames old when it is used; with
    ``follow`` (on by default), its position across the ray is where the frame's shadow
    edges put it (:mod:`lightest.solve.follow`). With a ``discovery`` (on by default in
    :func:`open_live`), each frame's change from the last is searched for a light that
    jumped (:mod:`lightest.solve.discover`), which is reported in its new direction, or
    one the answers dropped that came back on, reported where it was, until the solver
    answers for that frame or a later one. ``refined_by_ms``: how far into a frame its
    optional refinements (an edge re-step, a found light's placement and shading distance)
    must end, a later frame placing what one left (:func:`open_live` sets
    :data:`REFINED_BY_MS` without a lag); None: no deadline, the same work run to run.
    Each estimate's ``timing_ms`` has ``ratio``, the frame path's stages, ``wait``
    (handing the frame to the solver, and waiting for it), with the follow ``follow`` and
    with a discovery ``discover``.
    :attr:`solved_frame`: the frame whose solution the last estimate's lights come from;
    :attr:`waited`: whether the last estimate waited for the solver's whole solve.
    """

    def __init__(
        self,
        estimator: LightEstimator,
        background: BackgroundSolver,
        *,
        lag: int | None = None,
        predict: PredictConfig | None = None,
        follow: FollowConfig | None = None,
        discovery: Discovery | None = None,
        refined_by_ms: float | None = None,
    ) -> None:
        if lag is not None and lag < 1:
            msg = f"a lag of {lag} frames: it must be at least 1"
            raise ValueError(msg)
        self.estimator = estimator
        self.background = background
        self.lag = lag
        self.predict = PredictConfig() if predict is None else predict
        self._lights: list[TrackedLight] | None = None
        self._answers: list[Answer] = []  # those of the prediction's window, oldest first
        self._velocity: dict[int, npt.NDArray[np.float64]] = {}  # between the last answers
        self._steady: dict[int, npt.NDArray[np.float64]] = {}  # those carried on
        self.follow = FollowConfig() if follow is None else follow
        self._edges: dict[int, Edges] = {}  # the last answer's
        self._built: dict[int, EdgeModel] = {}  # moving lights' edges, built here
        # By id, the edges' bias on the frame of the last answer that found the light at
        # rest (see _rested), and the last frame whose edges moved it here.
        self._rest: dict[int, npt.NDArray[np.float64]] = {}
        self._moved: dict[int, int] = {}
        # By id, how far (m) its edges' bias changed between answers that had it still,
        # the last few; and the dead zones of the lights whose edges are that noisy.
        self._bias_changes: dict[int, list[float]] = {}
        self._zones: dict[int, float] = {}
        self.discovery = discovery
        self.refined_by_ms = refined_by_ms
        # Lights that jumped or came back on, found here: by id, the frame they were found
        # in and the light; and those the answers dropped, by id, since which answer's frame.
        self._found: dict[int, tuple[int, TrackedLight]] = {}
        # Those of them left unplaced, past their frame's deadline: by id, whether their
        # distance is to be taken from the shading (a jump's; a lost light keeps its own).
        self._unplaced: dict[int, bool] = {}
        self._gone: dict[int, tuple[int, TrackedLight]] = {}
        # The solver's ids of lights it took for new where the frame path had found one
        # that jumped, to the ids they are reported under; and every id it answered with
        # (a light back on keeps its id there, and is not new).
        self._aliases: dict[int, int] = {}
        self._solver_ids: set[int] = set()
        self._blocks: npt.NDArray[np.float32] | None = None  # the last frame's, in blocks
        self._lit: tuple[tuple[tuple[int, bytes], ...], npt.NDArray[np.float32]] | None = None
        self._shares: dict[int, float] = {}  # the last frame's, by id (0: not reported)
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
        lights = self._current(frame.timestamp)
        solver = self.estimator.solver
        # This frame's, the finds' and the follow's, and the time they have.
        refined_by = self.refined_by_ms
        deadline = None if refined_by is None else start + refined_by / 1e3
        resteps = Resteps(self.follow.resteps, deadline)
        found_at = time.perf_counter()
        if self.discovery is not None and self._rediscovered(ratios, lights, frame.index, resteps):
            lights = self._with_found(lights)
        followed_at = time.perf_counter()
        if self.follow.enabled:
            carried = lights
            lights = follow(
                solver,
                self._lights or [],
                carried,
                self._edges,
                ratios.delta,
                self._velocity,
                self.follow,
                self._rest,
                self._built,
                self._shares,
                resteps,
                self._zones,
            )
            moved = (x.id for x, y in zip(carried, lights, strict=True) if x is not y)
            self._moved |= dict.fromkeys(moved, frame.index)
        placed_at = time.perf_counter()
        if self._unplaced:
            lights = self._placed_late(lights, ratios, resteps)
        relit_at = time.perf_counter()
        estimate = solver.relight(ratios, lights, frame=frame.index, timestamp=frame.timestamp)
        # Those not reported were faint, or their shadow lit (out).
        self._shares = dict.fromkeys((x.id for x in lights), 0.0)
        self._shares |= {x.id: x.intensity for x in estimate.lights}
        timing = {"ratio": ratio_ms, "wait": wait_ms, **estimate.timing_ms}
        if self.follow.enabled:
            timing["follow"] = 1e3 * (placed_at - followed_at)
        if self.discovery is not None:  # the finds, and those left unplaced placed now
            timing["discover"] = 1e3 * (followed_at - found_at + relit_at - placed_at)
        timing["total"] = 1e3 * (time.perf_counter() - start)
        return dataclasses.replace(estimate, timing_ms=timing)

    def reset(self) -> None:
        """Forget the lights (a cut in the recording): the next frame waits for the solver."""
        self.background.reset()
        self._lights = None
        self._answers = []
        self._velocity, self._steady, self._edges, self._built = {}, {}, {}, {}
        self._rest, self._moved, self._bias_changes, self._zones = {}, {}, {}, {}
        self._found, self._gone, self._blocks, self._lit, self._shares = {}, {}, None, None, {}
        self._unplaced = {}
        self._aliases, self._solver_ids = {}, set()
        self._count = 0
        self.solved_frame = -1

    def _submit(self, ratios: FrameRatios, frame: RGBDFrame, *, full: bool = False) -> None:
        self.background.submit(ratios, frame=frame.index, timestamp=frame.timestamp, full=full)

    def _take(self, solved: Solved | None) -> None:
        if solved is None:
            return
        solved = self._aliased(solved)
        answer = Answer.of(solved.timestamp, solved.lights)
        ids = {x.id for x in solved.lights}
        if self._answers:
            last = self._answers[-1]
            self._velocity = velocities(last, answer, self.predict)
            self._rested(still(last, answer, self.predict), solved.edges, ids)
        self._answers = recent([*self._answers, answer], self.predict)
        self._steady = steady(self._answers, self.predict)
        # A light dropped is one gone out (or lost) for as long as the solver keeps its track.
        kept = self.estimator.solver.config.track.max_missed
        dropped = {x.id: (solved.frame, x) for x in self._lights or [] if x.id not in ids}
        self._gone = {
            light_id: (left, light)
            for light_id, (left, light) in (self._gone | dropped).items()
            if light_id not in ids and solved.frame - left <= kept
        }
        self._lights = solved.lights
        self.solved_frame = solved.frame
        self._edges = solved.edges
        # A light found here stays found until the solver answers for a frame that shows
        # its jump or its return (its answer then has it, or knows better).
        self._found = {
            light_id: (seen, found)
            for light_id, (seen, found) in self._found.items()
            if solved.frame < seen
        }
        self._unplaced = {i: v for i, v in self._unplaced.items() if i in self._found}

    def _aliased(self, solved: Solved) -> Solved:
        """``solved`` with its lights under the ids they are reported by. A lamp that jumped
        past the solver's track gate is a new light to it, and a client would see the lamp
        die and another be born where the frame path had already found it (default
        recording, frame 22: id 0 became 7). So a light the solver tracks anew within that
        gate of one the frame path found in a frame the answer covers (a jump, a return) is
        reported under the found one's id from then on, unless the solver has a light of
        that id there itself; one it has elsewhere (the lamp's old track, left on a faint
        fit) takes the new light's id in exchange."""
        native = {x.id: x for x in solved.lights}
        aliases = {new: old for new, old in self._aliases.items() if new in native}
        gate = self.estimator.solver.config.track.gate
        for light in solved.lights:
            if light.id in self._solver_ids or light.id in aliases:
                continue  # not new to the solver, or named already
            holders = {aliases.get(i, i): i for i in native}
            near = [
                (float(np.linalg.norm(found.position - light.position)), found_id)
                for found_id, (seen, found) in self._found.items()
                if seen <= solved.frame
                and (
                    found_id not in holders
                    or np.linalg.norm(native[holders[found_id]].position - found.position) > gate
                )
            ]
            distance, found_id = min(near, default=(np.inf, -1))
            if distance <= gate:
                if found_id in holders:
                    aliases[holders[found_id]] = light.id
                aliases[light.id] = found_id
        self._aliases = aliases
        self._solver_ids |= set(native)
        if not aliases:
            return solved
        lights = [dataclasses.replace(x, id=aliases.get(x.id, x.id)) for x in solved.lights]
        edges = {aliases.get(i, i): e for i, e in solved.edges.items()}
        return solved._replace(lights=lights, edges=edges)

    def _rested(self, still: set[int], edges: dict[int, Edges], ids: set[int]) -> None:
        """Keep the edges' bias of the lights at rest: ``still`` from the answer before to
        this one, not moved here by their edges since the frame of the one before, and
        whose edges say the same on both answers' frames (to ``follow.rest_tolerance``).
        The bias is then the alignment's own, not the lag of answers that a light moving on
        left behind, or that have not yet seen it move (:class:`~lightest.solve.follow.Edges`):
        answers that stall on a lamp find it still, and its edges moved on since. How far
        the bias changed between the two is a sample of the edges' own noise, which sets
        the light's dead zone (:attr:`FollowConfig.noise_zone`)."""
        changes = {
            light_id: (bias, float(np.linalg.norm(bias - before.bias)))
            for light_id in still
            if self._moved.get(light_id, -1) < self.solved_frame
            and light_id in edges
            and (bias := edges[light_id].bias) is not None
            and (before := self._edges.get(light_id)) is not None
            and before.bias is not None
        }
        resting = {
            light_id: bias
            for light_id, (bias, change) in changes.items()
            if change <= self.follow.rest_tolerance
        }
        self._rest = {i: bias for i, bias in self._rest.items() if i in ids} | resting
        self._moved = {i: seen for i, seen in self._moved.items() if i in ids}
        for light_id, (_, change) in changes.items():
            self._bias_changes.setdefault(light_id, []).append(change)
        kept = self.follow.noise_answers
        self._bias_changes = {i: c[-kept:] for i, c in self._bias_changes.items() if i in ids}
        self._zones = {
            i: max(self.follow.dead_zone, self.follow.noise_zone * float(np.median(c)))
            for i, c in self._bias_changes.items()
            if len(c) >= MIN_NOISE_ANSWERS
        }

    def _current(self, timestamp: float) -> list[TrackedLight]:
        """The last answer's lights as of ``timestamp``: those moving carried on at their
        velocities, those that jumped or came back on where the frame path found them."""
        lights = self._lights or []
        if self._steady:
            elapsed = timestamp - self._answers[-1].timestamp
            lights = predicted(lights, self._steady, elapsed, self.predict)
        return self._with_found(lights)

    def _with_found(self, lights: list[TrackedLight]) -> list[TrackedLight]:
        """``lights`` with those that jumped where the frame path found them, and those it
        found back on."""
        found = {light_id: light for light_id, (_, light) in self._found.items()}
        return [found.pop(x.id, x) for x in lights] + list(found.values())

    def _rediscovered(
        self, ratios: FrameRatios, lights: list[TrackedLight], frame: int, resteps: Resteps
    ) -> bool:
        """Whether a light jumped since the last frame, or came back on, or one the answers
        lost casts a shadow again (:mod:`lightest.solve.discover`): it is then where the
        frame's change puts it, or where it was, until the solver answers for this frame
        (placed on its shadow's edges with the frame's ``resteps``). Asked before the
        follow, of ``lights`` where the answers and their velocities put them: on a jump's
        frame the follow spends the frame's time on edges the lamp has left (7-9 ms, a
        render and a re-step, at tuned 101-3's jump home), which the frame's deadline then
        takes from the jump's placement."""
        assert self.discovery is not None
        ratio = self.discovery.blocks(ratios.delta)
        before, self._blocks = self._blocks, ratio
        solver = self.estimator.solver
        if before is None or solver.render is None or not (lights or self._gone):
            return False
        key = tuple((x.id, x.fitted.tobytes()) for x in lights)
        if self._lit is None or self._lit[0] != key:
            self._lit = (key, self.discovery.lit([x.visibility for x in lights]))
        centre = self.discovery.bank.centre
        directions = np.array([x.position - centre for x in lights]).reshape(-1, 3)
        shares = np.array([self._shares.get(x.id, np.nan) for x in lights])
        jump = self.discovery.jumped(ratio, before, self._lit[1], directions, shares)
        if jump is None:
            return False
        # A new shadow: a light known to be out whose own shadow it is came back on,
        # which explains it more simply than a jump.
        if self._returned(ratio, before, {x.id for x in lights}, frame):
            return True
        if jump.light is None:
            blocks = (ratio, before)
            return self._lost_found(
                jump.direction, lights, directions, blocks, ratios.delta, frame, resteps
            )
        shadow = 1.0 - self._lit[1][:, jump.light]
        old = lights[jump.light].position
        coarse = self.discovery.aimed(jump.direction, old, ratio, before, shadow)
        light = self._refined(lights, jump.light, coarse, ratios.delta, resteps, ratios)
        self._found[light.id] = (frame, light)
        self._rest.pop(light.id, None)  # its bias where it was
        late = " (past the frame's deadline: not placed)" if light.id in self._unplaced else ""
        at = np.round(light.position, 3)
        log.debug("frame %d: light %d jumped to %s%s", frame, light.id, at, late)
        return True

    def _refined(
        self,
        lights: list[TrackedLight],
        k: int,
        coarse: npt.NDArray[np.float64],
        delta: npt.NDArray[np.float32],
        resteps: Resteps,
        shading: FrameRatios | None = None,
    ) -> TrackedLight:
        """The ``k``-th of ``lights`` found anew at ``coarse``: placed on its shadow's edges
        on ``delta`` (:func:`~lightest.solve.follow.placed`), then, with the frame's ratios
        (``shading``), at the distance their shading puts it, its map rendered there. A
        frame past its deadline (``resteps``) leaves it at ``coarse`` and keeps it for a
        later frame to place (:meth:`_placed_late`)."""
        solver = self.estimator.solver
        placement = placed(solver, lights, k, coarse, delta, self.follow, self._shares, resteps)
        if shading is not None:
            light = self._at_shading_distance(lights, k, placement, shading, resteps)
        else:
            at = placement.position
            light = TrackedLight(lights[k].id, at, at, placement.visibility(solver, at))
        if placement.late:
            self._unplaced[light.id] = shading is not None
        else:
            self._unplaced.pop(light.id, None)
        return light

    def _placed_late(
        self, lights: list[TrackedLight], ratios: FrameRatios, resteps: Resteps
    ) -> list[TrackedLight]:
        """``lights`` with those an earlier frame found but left unplaced, past its deadline,
        placed on this frame's edges while it has time (:meth:`_refined`): the refinement
        spread over the frames after, until the solver answers for the one it was found in.
        """
        out = list(lights)
        for k, light in enumerate(lights):
            if light.id not in self._unplaced or not resteps.in_time():
                continue
            shading = ratios if self._unplaced[light.id] else None
            out[k] = self._refined(out, k, light.position, ratios.delta, resteps, shading)
            seen, _ = self._found[light.id]
            self._found[light.id] = (seen, out[k])
            at = np.round(out[k].position, 3)
            log.debug("light %d, found in frame %d, placed at %s", light.id, seen, at)
        return out

    def _at_shading_distance(
        self,
        lights: list[TrackedLight],
        k: int,
        placement: Placement,
        ratios: FrameRatios,
        resteps: Resteps,
    ) -> TrackedLight:
        """The ``k``-th of ``lights``, placed where it jumped, at the distance the frame's
        shading puts it along its ray (:func:`~lightest.solve.discover.shading_distance`),
        its map rendered there; where it was placed without shading, or past the frame's
        deadline (``resteps``)."""
        assert self.discovery is not None
        solver = self.estimator.solver
        centre = solver.centre
        at = placement.position
        light = TrackedLight(lights[k].id, at, at, placement.visibility(solver, at))
        if (
            not resteps.in_time(SHADING_DISTANCE_S)
            or ratios.shading is None
            or solver.falloff is None
            or centre is None
            or solver.render is None
        ):
            return light
        others = [*lights[:k], light, *lights[k + 1 :]]
        distance = shading_distance(
            solver.falloff,
            centre,
            np.stack([x.fitted for x in others]),
            np.stack([x.visibility for x in others]),
            k,
            ratios.shading,
            self.discovery.config,
        )
        if distance is None:
            return light
        at = at_distance(at, centre, distance)
        return TrackedLight(light.id, at, at, placement.visibility(solver, at))

    def _lost_found(
        self,
        direction: npt.NDArray[np.float64],
        lights: list[TrackedLight],
        rays: npt.NDArray[np.float64],
        blocks: tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]],
        delta: npt.NDArray[np.float32],
        frame: int,
        resteps: Resteps,
    ) -> bool:
        """Whether a new shadow that none of ``lights`` casts, in ``direction`` from the
        centre, is the light the answers dropped last (one lost as it moved, as a lamp
        carried fast may be, its shadow gone from where it was): it is then there, at its
        distance, aimed on the frame's block ratios and the last's (``blocks``), on its
        shadow's edges on ``delta``, until the solver answers for this frame. Not where the
        shadow is near one of ``lights`` (a faint one brightening), whose (K, 3) ``rays``
        from the centre are given."""
        assert self.discovery is not None
        shown = {x.id for x in lights}
        gone = [item for light_id, item in self._gone.items() if light_id not in shown]
        cosines = rays @ direction / np.linalg.norm(rays, axis=1)
        if not gone or (cosines > np.cos(np.radians(self.discovery.config.apart_deg))).any():
            return False
        _, lost = max(gone, key=lambda item: item[0])
        coarse = self.discovery.aimed(direction, lost.position, *blocks)
        light = self._refined([*lights, lost], len(lights), coarse, delta, resteps)
        self._found[light.id] = (frame, light)
        log.debug(
            "frame %d: light %d, lost, found at %s", frame, light.id, np.round(light.position, 3)
        )
        return True

    def _returned(
        self,
        ratio: npt.NDArray[np.float32],
        before: npt.NDArray[np.float32],
        shown: set[int],
        frame: int,
    ) -> bool:
        """Whether a light the answers dropped (one of those not ``shown``) came back on
        between the frames of the block ratios ``before`` and ``ratio``: its own shadow is
        where the frame darkened. It is then where it was, with its id and its map, until
        the solver answers for this frame."""
        assert self.discovery is not None
        gone = [light for light_id, (_, light) in self._gone.items() if light_id not in shown]
        lit = self.discovery.lit([x.visibility for x in gone])
        back = self.discovery.came_on(ratio, before, lit)
        if back is None:
            return False
        self._found[gone[back].id] = (frame, gone[back])
        self._unplaced.pop(gone[back].id, None)  # where it was
        log.debug("frame %d: light %d came back on", frame, gone[back].id)
        return True


@contextlib.contextmanager
def open_live(
    scene: SceneSetup,
    intrinsics: Intrinsics,
    config: EstimatorConfig | None = None,
    *,
    lag: int | None = None,
    predict: PredictConfig | None = None,
    follow: FollowConfig | None = None,
    discover: DiscoverConfig | None = None,
) -> Iterator[LiveEstimator]:
    """A :class:`LiveEstimator` of ``scene``: the frame path's estimator first, so that the
    solver's, in its process, reads the shadow maps this one computed from the cache; both
    closed on the way out. ``predict``, ``follow`` and ``discover``: options of the frame
    path's prediction, follow and discovery (all on by default),
    :mod:`lightest.solve.predict`, :mod:`lightest.solve.follow` and
    :mod:`lightest.solve.discover`. Without a ``lag``, each frame's optional refinements
    end :data:`REFINED_BY_MS` into it (:class:`LiveEstimator`)."""
    discover = DiscoverConfig() if discover is None else discover
    with (
        LightEstimator(scene, intrinsics, config=config) as estimator,
        BackgroundSolver(scene, intrinsics, config, follow) as background,
    ):
        discovery = estimator.discovery(discover) if discover.enabled else None
        live = LiveEstimator(
            estimator,
            background,
            lag=lag,
            predict=predict,
            follow=follow,
            discovery=discovery,
            refined_by_ms=REFINED_BY_MS if lag is None else None,
        )
        with _set_up_frozen():
            yield live


@contextlib.contextmanager
def _set_up_frozen() -> Iterator[None]:
    """Everything made so far (modules, the scene, the estimators) left out of the garbage
    collector's full collections until the end: a full collection walks every object, and
    one that fell in a frame took that frame 39-55 ms (106-2, 108-2; about one in 400
    frames), where the frame path takes 10."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
