"""Where a moving light is now, between two answers of a solver that runs behind it.

The live solver (:mod:`lightest.pipeline.background`) answers for a frame some frames after
that frame was taken, and a lamp carried at 1 m/s moves 3 cm a frame at 30 frames/s: by the
time an answer is used, the frame it describes is 3-8 frames old, its lamp 10-25 cm back.
The frame path therefore reports each light where the velocity fitted to its last few
answers carries it: the predict step of a constant-velocity tracking filter. Only a light
that moved at a lamp's speed, along a line over those answers, is carried, and only a short
time ahead: a static light holds exactly still, and a jump is not taken for a speed.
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

#: Fewest answers a velocity is fitted to: two fit any line.
MIN_FIT_ANSWERS = 3


@dataclass(frozen=True)
class PredictConfig:
    """``min_speed`` (m/s): a slower change between two answers is re-estimation, not motion;
    ``max_speed`` (m/s): a faster one is a jump or a light refitted, not motion. A light is
    carried at the velocity fitted to its answers of the last ``window`` seconds (three at
    least: four answers three frames apart at 30 frames/s, more where the solver answers
    more often) where they lie along that line to within ``noise`` (m, the answers' own
    scatter, RMS) plus ``scatter`` times the distance it moved over them: a step (a jump,
    a refit) does not.
    ``horizon`` (s): farthest ahead of its answer's frame a light is carried (an answer
    that old is a solver that fell behind, and the lamp may have stopped). ``enabled``: off
    reports each light where its last answer put it."""

    min_speed: float = 0.05
    max_speed: float = 3.0
    window: float = 0.35
    noise: float = 0.02
    scatter: float = 0.1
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


def steady(answers: Sequence[Answer], config: PredictConfig) -> dict[int, Array]:
    """Velocities (m/s, (3,)) of the lights of the last of ``answers`` (oldest first) that
    moved at a lamp's speed along a line over their answers of the last ``config.window``
    seconds, by id: the least-squares fit of position over time. Two answers' difference
    is the velocity of their errors as much as the lamp's (answers a few centimetres off
    and a tenth of a second apart are half a metre a second off), which a fit over more
    of them averages."""
    if not config.enabled or not answers:
        return {}
    answers, out = recent(answers, config), {}
    for light_id in answers[-1].positions:
        held = _holding(answers, light_id)
        if len(held) < MIN_FIT_ANSWERS:
            continue
        times = np.array([a.timestamp for a in held])
        positions = np.array([a.positions[light_id] for a in held])
        span = float(times[0] - times[-1])
        times -= times.mean()
        positions -= positions.mean(axis=0)
        velocity = times @ positions / float(times @ times)
        speed = float(np.linalg.norm(velocity))
        scatter = float(np.sqrt(np.mean(np.sum((positions - np.outer(times, velocity)) ** 2, 1))))
        if (
            config.min_speed <= speed <= config.max_speed
            and scatter <= config.noise + config.scatter * speed * span
        ):
            out[light_id] = velocity
    return out


def recent(answers: Sequence[Answer], config: PredictConfig) -> list[Answer]:
    """The last of ``answers`` (oldest first) that a velocity is fitted over, in order:
    back from the last while within ``config.window`` seconds of it and before the one
    after them (a clock that went back ends them)."""
    out: list[Answer] = []
    for answer in reversed(answers):
        if out and (
            answer.timestamp >= out[-1].timestamp
            or out[0].timestamp - answer.timestamp > config.window
        ):
            break
        out.append(answer)
    return out[::-1]


def _holding(answers: Sequence[Answer], light_id: int) -> list[Answer]:
    """The last of ``answers`` that have the light, newest first, back to one without it."""
    held: list[Answer] = []
    for answer in reversed(answers):
        if light_id not in answer.positions:
            break
        held.append(answer)
    return held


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
