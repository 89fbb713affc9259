"""Where a light is now, across the ray, from the frame's own shadow edges.

The live solver (:mod:`lightest.pipeline.background`) answers for a frame some frames after
it was taken, and at 1 m/s a lamp is 10-25 cm past its answer by the time the answer is
used; a velocity (:mod:`lightest.solve.predict`) says where it would be had it kept on, but
the solver sees motion only an answer or two late, and its answers wander. The frame itself
says where the lamp is across the ray from the scene centre, which is where shadows
resolve a move: one Gauss-Newton step aligns the light's shadow edge with the frame's on
maps rendered once per map (:func:`~lightest.solve.align.edge_move`, no render a frame),
and that part of its position is taken from the frame (:func:`followed`); along the ray,
where shadows hardly change, the velocity keeps it. A moving light predicted farther from
its answer than its edges reach has them built where it is predicted (one render).

The solver's process builds each light's edges when its map moves and measures them on the
frame it answered for (:func:`answer_edges`): what the edges say there is the alignment's
own bias for that light (a penumbra, a map a little off), which a light that holds still
must not be moved by. So a light the answers did not move is followed only by how far its
edges moved since its answer, and only past ``dead_zone``. Where the answers lag a light
that has moved on (they have not seen it move, or stalled), that bias is also their lag:
such a light is followed off the bias its edges had when it was last at rest, which the
frame path keeps.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.solve.align import (
    AlignConfig,
    EdgeModel,
    at_distance,
    edge_maps,
    edge_model,
    edge_move,
)

if TYPE_CHECKING:
    from collections.abc import Container, Mapping, Sequence

    import numpy.typing as npt

    from lightest.solve.solver import LightSolver
    from lightest.solve.state import TrackedLight

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FollowConfig:
    """``offset`` (m): how far off a light its edges' derivative maps are rendered (moves
    to follow are 5-25 cm, and a short offset moves a map's edge by less than a sample,
    which biases the step short); ``max_step`` (m): the longest move off its map that the
    edges may give; ``dead_zone`` (m): a light its answers did not move is followed from
    this far (shorter moves are the alignment's noise); ``rebuild`` (m): a light's edges
    are built again once its map moved farther (the joint fit moves a still light's map by
    millimetres whenever another light changes, which its bias absorbs; a light found
    farther off its edges is not followed on them); ``relinearise`` (m): a moving light
    predicted farther from the edges at hand has them built where it is predicted (one
    render); ``restep`` (m): after a step longer than this, edges are built where it put
    the light and their step taken too if longer than ``relinearise``, ``resteps`` times a
    frame at most, all lights and those found anew together (:class:`Resteps`; a render
    each, so that a frame's work stays bounded whatever the lights do); ``rest_tolerance``
    (m): the most its edges may say differently on two answers' frames for the bias of the
    later to be taken as its bias at rest; ``noise_zone``: a still light's dead zone is at
    least this many times the median change of its edges' bias between the last
    ``noise_answers`` answers that had it still (the edges' own noise: a soft or a far
    lamp's shadow edge wanders by centimetres from frame to frame, and a dead zone under
    that noise moves the light back and forth; 2.6 medians is the 1 % tail of that change
    for noise alike across the ray); ``significance``: nor is a still light followed by a
    move of its edges within this many standard errors of their step
    (:class:`~lightest.solve.align.EdgeStep`): a far or faint lamp's edges wander by more
    than the dead zone from the first frames, before its answers tell their noise. The
    rest of the alignment's options are the solver's
    (:class:`~lightest.solve.align.AlignConfig`).
    ``enabled``: off, lights are carried on their velocities alone."""

    offset: float = 0.25
    max_step: float = 0.3
    dead_zone: float = 0.03
    rebuild: float = 0.02
    relinearise: float = 0.05
    restep: float = 0.1
    resteps: int = 1
    rest_tolerance: float = 0.01
    noise_zone: float = 2.6
    noise_answers: int = 8
    significance: float = 3.0
    enabled: bool = True

    def align(self, base: AlignConfig) -> AlignConfig:
        return dataclasses.replace(base, offset=self.offset, max_step=self.max_step)


#: Seconds an edge model and its step take on a 2-core CPU renderer (three maps rendered,
#: their distance transforms; 6 ms at the median and 8 at p90 over the jumps of three
#: recordings): what a re-step or a jump's placement asks of a frame's deadline.
EDGE_MODEL_S = 0.007


@dataclass
class Resteps:
    """What is ``left`` of a frame's :attr:`FollowConfig.resteps`: each is a render (an
    edge model, 6-8 ms on a CPU renderer), and a jump's frame may ask for several. With a
    ``deadline`` (a :func:`time.perf_counter` time), none is started that would end past
    it, nor a jump's other refinements that ask :meth:`in_time`: a frame that got little
    of the CPU still ends within its budget, its lights less refined (``lightest serve``;
    without one, a run's work is the same run to run)."""

    left: int
    deadline: float | None = None

    def in_time(self, cost: float = EDGE_MODEL_S) -> bool:
        """Whether work of ``cost`` seconds started now ends by the deadline (always,
        without one)."""
        return self.deadline is None or time.perf_counter() + cost <= self.deadline

    def take(self) -> bool:
        """Whether one is left, and time for it, taking it."""
        if self.left <= 0 or not self.in_time():
            return False
        self.left -= 1
        return True


class Edges(NamedTuple):
    """A light's edges as of its answer: the ``model`` of its map, and the move they gave
    on the answer's own frame (``bias``; None where too few edges were seen there). The
    bias is the alignment's own (a penumbra, a map a little off) where the answer is at
    its light, but behind a moving light whose answers lag it, it is also that lag, which
    a follow must not take off."""

    model: EdgeModel
    bias: Array | None


def answer_edges(
    solver: LightSolver,
    lights: Sequence[TrackedLight],
    delta: npt.NDArray[np.float32],
    built: dict[int, EdgeModel],
    config: FollowConfig,
) -> dict[int, Edges]:
    """By id, the :class:`Edges` of the solver's answer ``lights`` on its frame's ratio map
    ``delta``; ``built`` (by id) keeps the models, rebuilt where a light's map moved
    farther than ``config.rebuild``."""
    if not config.enabled or solver.render is None or solver.grid is None:
        return {}
    align = config.align(solver.config.align)
    casting = solver.casting(lights, delta)
    out = {}
    for k, light in enumerate(lights):
        model = built.get(light.id)
        if model is None or _off(light.fitted, model) > config.rebuild:
            model = _edge_model(solver, light.fitted, align, light.visibility)
        built[light.id] = model
        regions = solver.regions(lights, k, casting)
        move, count, _ = edge_move(model, delta, regions=regions, config=align)
        out[light.id] = Edges(model, move if count >= align.min_edge else None)
    for light_id in set(built) - set(out):
        del built[light_id]
    return out


def follow(
    solver: LightSolver,
    answered: Sequence[TrackedLight],
    lights: Sequence[TrackedLight],
    edges: dict[int, Edges],
    delta: npt.NDArray[np.float32],
    moving: Container[int],
    config: FollowConfig,
    rest: Mapping[int, Array] | None = None,
    built: dict[int, EdgeModel] | None = None,
    shares: Mapping[int, float] | None = None,
    resteps: Resteps | None = None,
    zones: Mapping[int, float] | None = None,
) -> list[TrackedLight]:
    """``lights`` (the ``answered`` ones as of now: carried on, some found elsewhere) with
    their positions across the ray taken from the frame's edges on ``delta``: a light that
    is ``moving`` (by id: its answers moved it) where its edges put it, on edges
    linearised near where it is predicted (:func:`_moving_model`; ``built``, by id, keeps
    those the frame path built, whose map, nearer than its answer's, it then has for the
    frame's intensities), one that is not by how far its edges moved since its
    answer, past ``config.dead_zone``, and then off its ``rest`` bias where there is one
    (by id: the bias its edges had on the frame of an answer that found it at rest, not the
    last answer's, which may be a lag; see :class:`Edges`). ``shares``: the last frame's,
    by id (:meth:`~lightest.solve.solver.LightSolver.casting`); ``resteps``: what is left
    of the frame's (all of ``config.resteps`` if None); ``zones``: by id, the dead zone of
    a light whose edges are noisier than ``config.dead_zone`` allows for."""
    align = config.align(solver.config.align)
    rest = {} if rest is None else rest
    built = {} if built is None else built
    resteps = Resteps(config.resteps) if resteps is None else resteps
    zones = {} if zones is None else zones
    casting = solver.casting(answered, delta, shares)
    out = list(lights)
    for k, light in enumerate(lights):
        known = edges.get(light.id)
        bias = None  # of a light not moving: what its edges said on its answer's frame
        if light.id in moving:
            if not np.array_equal(light.fitted, answered[k].fitted):
                continue  # found elsewhere since
            model = _moving_model(solver, light, known, built, align, config)
        elif (
            known is None or known.bias is None or _off(light.fitted, known.model) > config.rebuild
        ):
            continue  # no edges (none seen on its answer's frame), or found elsewhere since
        else:
            model, bias = known.model, known.bias
        regions = solver.regions(answered, k, casting)
        if bias is None:
            predicted = light.position
            aligned = _aligned(solver, model, predicted, delta, regions, align, config, resteps)
            if aligned is None:
                continue  # the shadow left the band its edge model covers: a jump, or out
            position, last = aligned
            if last is not model:
                built[light.id] = last
            if last.own is None:
                out[k] = dataclasses.replace(light, position=position)
            else:  # its map where its edges were built here, nearer than its answer's
                out[k] = dataclasses.replace(
                    light, position=position, fitted=last.position, visibility=last.own
                )
            continue
        move, count, error = edge_move(model, delta, regions=regions, config=align)
        if count < align.min_edge:
            continue
        zone = max(zones.get(light.id, config.dead_zone), config.significance * error)
        if np.linalg.norm(move - bias) < zone:
            continue
        if light.id in rest:
            move, origin = move - rest[light.id], model.position
        else:
            move, origin = move - bias, answered[k].position
        position = followed(light.position, origin, move, model.axes)
        out[k] = dataclasses.replace(light, position=position)
    for light_id in set(built) - {x.id for x in lights}:
        del built[light_id]
    return out


def _moving_model(
    solver: LightSolver,
    light: TrackedLight,
    known: Edges | None,
    built: dict[int, EdgeModel],
    align: AlignConfig,
    config: FollowConfig,
) -> EdgeModel:
    """The edges of a moving light linearised near where it is predicted: its answer's
    (``known``) or the last one the frame path ``built`` while within
    ``config.relinearise`` of it, else built there (one render, ~2-5 ms): at 1 m/s a
    lamp's shadow leaves the band of its answer's edges in a few frames."""
    for model in (None if known is None else known.model, built.get(light.id)):
        if model is not None and _off(light.position, model) <= config.relinearise:
            return model
    built[light.id] = _edge_model(solver, light.position, align)
    return built[light.id]


def _aligned(
    solver: LightSolver,
    model: EdgeModel,
    predicted: Array,
    delta: npt.NDArray[np.float32],
    regions: npt.NDArray[np.integer] | None,
    align: AlignConfig,
    config: FollowConfig,
    resteps: Resteps,
) -> tuple[Array, EdgeModel] | None:
    """Where the frame's edges on ``delta`` put a light ``predicted`` (3,) along its ray
    (at its distance from the centre: a step across the ray of a few tenths of a metre
    would move it out by centimetres), by Gauss-Newton from its edges ``model``, and the
    edges last built; None where the step sees too few edges. A lamp moved in a frame past
    its edges' reach (a jump its follow took) is left part way by one step, and stays there
    while the frame holds: after a step longer than ``config.restep``, edges are built
    where it put the light (one render, while ``resteps`` has one left) and the step they
    give is taken if longer than ``config.relinearise``. Shorter, the edges before were
    near enough, and what the new ones say is their own bias at the light (a penumbra, its
    distance a little off), which the step taken on edges built off it does not have."""
    centre = solver.centre
    assert centre is not None
    distance = float(np.linalg.norm(predicted - centre))
    out: Array | None = None
    while True:
        move, count, _ = edge_move(model, delta, regions=regions, config=align)
        length = float(np.linalg.norm(move))
        if count < align.min_edge or (out is not None and length <= config.relinearise):
            break
        out = at_distance(followed(predicted, model.position, move, model.axes), centre, distance)
        if length <= config.restep or not resteps.take():
            break
        model = _edge_model(solver, out, align)
    return None if out is None else (out, model)


def _off(position: Array, model: EdgeModel) -> float:
    """How far (m) ``position`` (a light's map's, or where it is predicted) is from where
    its edge model was built."""
    return float(np.linalg.norm(position - model.position))


def followed(predicted: Array, origin: Array, move: Array, axes: Array) -> Array:
    """A light's ``predicted`` position (3,) with its part across the ray (the ``axes``
    (2, 3)) replaced by the ``move`` (3,) off ``origin`` that the frame's edges give; along
    the ray, the prediction's."""
    ahead = predicted - origin
    return origin + move + ahead - axes.T @ (axes @ ahead)


class Placement(NamedTuple):
    """Where a light found anew was placed (``position``), and the map of the edges that
    placed it (``near``, rendered at ``near_at``). Where their step left it where they were
    built (edges built again where a long step put it, whose own step was short), that is
    its own map: a render saved on a jump's frame, the frame that renders most."""

    position: Array
    near: npt.NDArray[np.float32]
    near_at: Array
    late: bool = False  # not placed: the frame was past its deadline

    def visibility(self, solver: LightSolver, position: Array) -> npt.NDArray[np.float32]:
        """The map of the light at ``position`` (its own, or one along its ray): ``near``
        where it was rendered there, else one render."""
        assert solver.render is not None
        if np.array_equal(position, self.near_at):
            return self.near
        return solver.render(position[None])[0].astype(np.float32)


def placed(
    solver: LightSolver,
    lights: Sequence[TrackedLight],
    k: int,
    position: Array,
    delta: npt.NDArray[np.float32],
    config: FollowConfig,
    shares: Mapping[int, float] | None = None,
    resteps: Resteps | None = None,
) -> Placement:
    """The ``k``-th of ``lights``, found anew at a coarse ``position`` (a jump's direction
    on a bank of them), moved across its ray by Gauss-Newton steps of its shadow's edges
    onto the (N,) ``delta``'s where the others cast none (``shares``: the last frame's, by
    id; ``resteps``: what is left of the frame's, see :func:`_aligned`): a bank's
    directions are degrees apart, centimetres at the lamps' distances, which edges
    resolve. Past the frame's deadline (``resteps``) it stays at ``position``. Its map is
    left to :meth:`Placement.visibility`, as the caller may move it along its ray first."""
    assert solver.render is not None
    resteps = Resteps(config.resteps) if resteps is None else resteps
    late = not resteps.in_time()
    if not config.enabled or solver.grid is None or late:
        own = solver.render(position[None])[0].astype(np.float32)
        return Placement(position, own, position, late)
    align = config.align(solver.config.align)
    model = _edge_model(solver, position, align)
    assert model.own is not None
    regions = solver.regions(lights, k, solver.casting(lights, delta, shares))
    aligned = _aligned(solver, model, position, delta, regions, align, config, resteps)
    if aligned is None:
        return Placement(position, model.own, position)
    at, last = aligned
    assert last.own is not None
    return Placement(at, last.own, last.position)


def _edge_model(
    solver: LightSolver,
    position: Array,
    align: AlignConfig,
    own: npt.NDArray[np.floating] | None = None,
) -> EdgeModel:
    """The :class:`EdgeModel` of a light at ``position``: with ``own`` (its map there, an
    answer's) given, only the derivative maps are rendered; without, its map is rendered
    with them in one draw and kept with the model (:attr:`EdgeModel.own`)."""
    assert solver.render is not None and solver.grid is not None
    axes, off = edge_maps(position, solver.centre, align.offset)
    if own is not None:
        maps = np.concatenate([np.asarray(own)[None], solver.render(off)])
        return edge_model(position, axes, maps, solver.grid, align)
    maps = np.asarray(solver.render(np.vstack([position[None], off])))
    model = edge_model(position, axes, maps, solver.grid, align)
    return model._replace(own=maps[0].astype(np.float32))
