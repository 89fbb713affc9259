"""Where a moving light is now, between two answers of a solver that runs behind it.

The live solver (:mod:`lightest.pipeline.background`) answers for a frame some frames after
that frame was taken, and a lamp carried at 1 m/s moves 3 cm a frame at 30 frames/s: by the
time an answer is used, the frame it describes is 3-8 frames old, its lamp 10-25 cm back.
The frame path therefore reports each light where the velocity between its last two answers
carries it: the predict step of a constant-velocity tracking filter. Only a light that moved
at a lamp's speed, and at much the same velocity over its last three answers, is carried,
and only a short time ahead: a static light holds exactly still, and neither a jump nor a
refinement closing in on a light that appeared is taken for a speed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

    from lightest.solve.state import TrackedLight

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PredictConfig:
    """``min_speed`` (m/s): a slower change between two answers is re-estimation, not motion;
    ``max_speed`` (m/s): a faster one is a jump or a light refitted, not motion;
    ``agreement``: the most a velocity may differ from the one before it, relative to its
    speed, and still be taken as steady; ``horizon``
    (s): farthest ahead of its answer's frame a light is carried (an answer that old is a
    solver that fell behind, and the lamp may have stopped). ``enabled``: off reports each
    light where its last answer put it."""

    min_speed: float = 0.05
    max_speed: float = 3.0
    agreement: float = 0.5
    horizon: float = 0.3
    enabled: bool = True


class Answer(NamedTuple):
    """A solver's lights for the frame at ``timestamp`` (s): reported positions by id."""

    timestamp: float
    positions: dict[int, Array]

    @classmethod
    def of(cls, timestamp: float, lights: Sequence[TrackedLight]) -> Answer:
        return cls(timestamp, {light.id: light.position for light in lights})


def velocities(earlier: Answer, later: Answer, config: PredictConfig) -> dict[int, Array]:
    """Velocities (m/s, (3,)) of the lights of both answers that moved at a lamp's speed
    between them, by id (see :func:`steady`)."""
    if not config.enabled:
        return {}
    return {
        light_id: velocity
        for light_id, velocity in _between(earlier, later).items()
        if config.min_speed <= np.linalg.norm(velocity) <= config.max_speed
    }


def still(earlier: Answer, later: Answer, config: PredictConfig) -> set[int]:
    """Ids of the lights of both answers that moved slower than ``config.min_speed``
    between them (re-estimation, not motion)."""
    return {
        light_id
        for light_id, velocity in _between(earlier, later).items()
        if np.linalg.norm(velocity) < config.min_speed
    }


def _between(earlier: Answer, later: Answer) -> dict[int, Array]:
    """Velocities (m/s, (3,)) of all the lights of both answers, by id; none between
    answers out of order."""
    elapsed = later.timestamp - earlier.timestamp
    if elapsed <= 0:
        return {}
    return {
        light_id: (position - earlier.positions[light_id]) / elapsed
        for light_id, position in later.positions.items()
        if light_id in earlier.positions
    }


def steady(
    before: dict[int, Array], now: dict[int, Array], config: PredictConfig
) -> dict[int, Array]:
    """The velocities ``now`` that agree with those ``before`` (of the answers before)."""
    return {
        light_id: velocity
        for light_id, velocity in now.items()
        if light_id in before
        and np.linalg.norm(velocity - before[light_id])
        <= config.agreement * np.linalg.norm(velocity)
    }


def predicted(
    lights: Sequence[TrackedLight],
    velocity: dict[int, Array],
    elapsed: float,
    config: PredictConfig,
) -> list[TrackedLight]:
    """``lights`` of an answer for a frame ``elapsed`` seconds back, reported where their
    velocities carry them by now (their maps stay where the solver rendered them)."""
    ahead = min(max(elapsed, 0.0), config.horizon)
    return [
        dataclasses.replace(x, position=x.position + ahead * velocity[x.id])
        if x.id in velocity
        else x
        for x in lights
    ]
