"""What the light solver carries from one frame to the next, as plain values.

Every light has one identity, its ``id``, from the frame it is detected in to the frame it is
retired: selection, refinement, the joint fit, the drift probes and the published estimate
all name it so. A light's refinement in progress (a :class:`~lightest.solve.refine.Search`)
and its drift probes are part of it, so a stage that takes a :class:`SolverState` and
returns another hides nothing between frames.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment

from lightest.solve.align import at_distance

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

    from lightest.solve.drift import Probes
    from lightest.solve.joint import Prior
    from lightest.solve.refine import Search

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TrackConfig:
    """``gate`` (m): farthest a light found anew is taken for a tracked one that moved (at
    the tracked one's distance from the centre where searches leave distances to the joint
    fit, :func:`match_tracks`); ``moved_gate`` (m): the same for a light chosen in the last
    frame (None: ``gate``; a wider one keeps ids through jumps at a cost, see
    docs/tuning.md); ``snap_distance`` (m): a larger change of the fitted position is taken
    as a move, a smaller one (re-estimation noise) is blended in by ``smoothing`` per frame;
    ``max_missed``: frames a light survives unseen (its map stays in the selection pool, so
    a light switched back on keeps its id)."""

    gate: float = 0.5
    moved_gate: float | None = None
    snap_distance: float = 0.05
    smoothing: float = 0.5
    max_missed: int = 30


@dataclass(frozen=True)
class TrackedLight:
    """One light from detection to retirement.

    ``position``: reported (smoothed) position; ``fitted``: where its (N,) ``visibility``
    was rendered; ``missed``: frames since it was last chosen. ``search``: its refinement
    in progress (None when settled), ``candidate``: the grid candidate it was found at while
    that first refinement runs (a search that runs onto another light makes it a fringe
    candidate). ``aligning``: its shadow's edge is being aligned with the frame's, a step a
    frame (:mod:`lightest.solve.align`), ``steps`` it took so far, ``still`` the steps in a
    row that hardly moved it
    and ``velocity`` (3,) m per frame its last step, which the next one starts ahead by.
    ``anchor``: where its refinement ended, whose direction the joint fit holds it near.
    ``probes``: maps around it that notice a move shorter than the grid resolves;
    ``suspect``: the probe that gained in the last frame, short of a move
    (:class:`~lightest.solve.drift.Drift`). ``prior``: what the joint fits since its
    shadows last placed it know of its position (:class:`~lightest.solve.joint.Prior`;
    it holds while the same lights are chosen; shadows that move a settled light across
    its ray carry what it knows of its distance along).
    """

    id: int
    position: Array
    fitted: Array
    visibility: npt.NDArray[np.float32]
    missed: int = 0
    search: Search | None = None
    candidate: int | None = None
    anchor: Array | None = None
    probes: Probes | None = None
    suspect: int | None = None
    aligning: bool = False
    steps: int = 0
    still: int = 0
    velocity: Array | None = None
    prior: Prior | None = None

    @property
    def settled(self) -> bool:
        return self.search is None and not self.aligning


@dataclass(frozen=True)
class SolverState:
    """Everything the solver knows between frames.

    ``lights``: tracked lights, oldest first; ``next_id``: the id of the next new light;
    ``anchor``: the (N,) ratio map the lights were last selected on (held frames compare
    with it); ``chosen``: the ids of the last frame's lights, in selection order;
    ``fringe``: grid candidates whose refinement ran onto a chosen light, passed over while
    the lights stay; ``joint_passes``: passes of the joint position fit still to run.
    """

    lights: tuple[TrackedLight, ...] = ()
    next_id: int = 0
    anchor: npt.NDArray[np.float32] | None = None
    chosen: tuple[int, ...] = ()
    fringe: frozenset[int] = field(default_factory=frozenset)
    joint_passes: int = 0

    def light(self, light_id: int) -> TrackedLight:
        return self.lights[self.index()[light_id]]

    def index(self) -> dict[int, int]:
        """Position in ``lights`` of each id."""
        return {light.id: k for k, light in enumerate(self.lights)}

    def with_lights(self, lights: Sequence[TrackedLight]) -> SolverState:
        """This state with ``lights`` replacing those of the same ids (others kept)."""
        changed = {light.id: light for light in lights}
        return dataclasses.replace(
            self, lights=tuple(changed.get(light.id, light) for light in self.lights)
        )


def match_tracks(
    positions: Sequence[Array],
    lights: Sequence[TrackedLight],
    config: TrackConfig,
    centre: Array | None = None,
) -> dict[int, int]:
    """Hungarian matching of lights found anew at ``positions`` to ``lights`` not chosen
    this frame, on distance within their gates: {position index: light id}. With a
    ``centre``, each position is taken at each light's distance from it, as a light
    matched so keeps its distance (a grid pick's distance is its shell's, the direction is
    what the shadow tells)."""
    if not len(positions) or not len(lights):
        return {}
    tracked = np.stack([light.position for light in lights])
    found = np.stack(positions)[:, None]  # (P, 1, 3), or (P, L, 3) at each light's distance
    if centre is not None:
        found = at_distance(found, centre, np.linalg.norm(tracked - centre, axis=1)[None])
    cost = np.linalg.norm(found - tracked[None], axis=2)
    moved = config.gate if config.moved_gate is None else config.moved_gate
    gates = np.array([moved if x.missed == 0 else config.gate for x in lights])
    rows, cols = linear_sum_assignment(np.where(cost <= gates, cost, 1e6))
    return {int(r): lights[c].id for r, c in zip(rows, cols, strict=True) if cost[r, c] <= gates[c]}


def smoothed(previous: Array, fitted: Array, config: TrackConfig) -> Array:
    """The reported position after a fit at ``fitted``: a jump is taken at once, a small
    change blended in (a static light stays still, a real move is followed)."""
    change = fitted - previous
    if np.linalg.norm(change) > config.snap_distance:
        return np.array(fitted, dtype=np.float64)
    return previous + config.smoothing * change
