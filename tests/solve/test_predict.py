"""Lights carried on at their velocity between a late solver's answers."""

from __future__ import annotations

import numpy as np

from lightest.solve import TrackedLight
from lightest.solve.predict import (
    Answer,
    PredictConfig,
    predicted,
    steady,
    still,
    velocities,
)


def _tracked(light_id: int, position) -> TrackedLight:
    position = np.array(position, dtype=np.float64)
    return TrackedLight(light_id, position, position, np.ones(4, np.float32))


def test_a_lamp_moving_steadily_is_carried_on_at_its_velocity() -> None:
    # Light 0 moves 3 cm along x in 1/30 s (0.9 m/s); light 1 stays where it is.
    earlier = Answer.of(1.0, [_tracked(0, [0.0, 0.0, 2.0]), _tracked(1, [1.0, 0.0, 2.0])])
    lights = [_tracked(0, [0.03, 0.0, 2.0]), _tracked(1, [1.0, 0.0, 2.0])]
    later = Answer.of(1.0 + 1 / 30, lights)
    velocity = velocities(earlier, later, PredictConfig())
    assert list(velocity) == [0]
    np.testing.assert_allclose(velocity[0], [0.9, 0.0, 0.0], atol=1e-9)
    # Four frames later it is 12 cm on; the static light is the very same object.
    now = predicted(lights, velocity, 4 / 30, PredictConfig())
    np.testing.assert_allclose(now[0].position, [0.15, 0.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(now[0].fitted, lights[0].fitted)
    assert now[1] is lights[1]


def test_jumps_and_re_estimation_noise_are_not_taken_for_speeds() -> None:
    config = PredictConfig(min_speed=0.05, max_speed=3.0)
    earlier = Answer.of(0.0, [_tracked(0, [0.0, 0.0, 2.0]), _tracked(1, [1.0, 0.0, 2.0])])
    # In 0.1 s light 0 jumps 0.6 m (6 m/s) and light 1 shifts by 3 mm (0.03 m/s).
    later = Answer.of(0.1, [_tracked(0, [0.6, 0.0, 2.0]), _tracked(1, [1.003, 0.0, 2.0])])
    assert velocities(earlier, later, config) == {}
    # A light new in the later answer has no velocity, nor one from an answer out of order.
    new = Answer.of(0.1, [_tracked(2, [0.05, 0.0, 2.0])])
    assert velocities(earlier, new, config) == {}
    assert velocities(later, earlier, config) == {}


def test_a_light_is_carried_no_farther_than_the_horizon() -> None:
    lights = [_tracked(0, [0.0, 0.0, 2.0])]
    velocity = {0: np.array([0.0, 1.0, 0.0])}
    config = PredictConfig(horizon=0.2)
    far = predicted(lights, velocity, 5.0, config)
    np.testing.assert_allclose(far[0].position, [0.0, 0.2, 2.0], atol=1e-9)
    # An answer newer than the frame (a clock that went back) carries nothing.
    np.testing.assert_allclose(predicted(lights, velocity, -1.0, config)[0].position, [0, 0, 2])


def test_a_light_still_between_answers_is_one_moved_slower_than_a_lamp() -> None:
    config = PredictConfig(min_speed=0.05)
    earlier = Answer.of(0.0, [_tracked(0, [0.0, 0.0, 2.0]), _tracked(1, [1.0, 0.0, 2.0])])
    # In 0.1 s light 0 shifts by 3 mm (re-estimation), light 1 by 3 cm (a lamp carried).
    later = Answer.of(0.1, [_tracked(0, [0.003, 0.0, 2.0]), _tracked(1, [1.03, 0.0, 2.0])])
    assert still(earlier, later, config) == {0}
    # Nor is a light new in the later answer, or either in an answer out of order, still.
    assert still(earlier, Answer.of(0.1, [_tracked(2, [0.0, 0.0, 2.0])]), config) == set()
    assert still(later, earlier, config) == set()


def _answers(times, xs_by_id) -> list[Answer]:
    """Answers at ``times`` with light ``i`` at x = ``xs_by_id[i][k]`` (None: not in it)."""
    return [
        Answer.of(
            t, [_tracked(i, [xs[k], 0.0, 2.0]) for i, xs in xs_by_id.items() if xs[k] is not None]
        )
        for k, t in enumerate(times)
    ]


def test_a_lamp_moving_steadily_is_carried_at_the_velocity_fitted_over_its_answers() -> None:
    # Light 0 moves at 0.8 m/s along x; each answer is 3 cm off, alternately ahead and behind
    # (a budgeted solver's answers). Light 1 stays put.
    times = [0.0, 0.1, 0.2, 0.3]
    scatter = np.array([0.03, -0.03, 0.03, -0.03])
    answers = _answers(times, {0: 0.8 * np.array(times) + scatter, 1: [1.0] * 4})
    # The last two answers' difference is a quarter of the speed; the two before, 1.4 m/s.
    last = velocities(answers[-2], answers[-1], PredictConfig())[0][0]
    before = velocities(answers[-3], answers[-2], PredictConfig())[0][0]
    assert last < 0.25 and before > 1.35
    velocity = steady(answers, PredictConfig())
    assert list(velocity) == [0]
    assert abs(velocity[0][0] - 0.8) < 0.15 and np.allclose(velocity[0][1:], 0.0)


def test_a_jump_or_too_few_answers_give_no_velocity() -> None:
    config = PredictConfig()
    times = [0.0, 0.1, 0.2, 0.3]
    # A jump of 30 cm between the second and the third answer is a step, not a line.
    assert steady(_answers(times, {0: [0.0, 0.0, 0.3, 0.3]}), config) == {}
    # Two answers fit any line; a light missing from an answer starts anew after it.
    moving = 0.8 * np.array(times)
    assert steady(_answers(times[:2], {0: moving[:2]}), config) == {}
    assert steady(_answers(times, {0: [moving[0], None, *moving[2:]]}), config) == {}
    assert 0 in steady(_answers(times, {0: [None, *moving[1:]]}), config)
    # Nor does a clock that went back: the answers before it are not counted.
    assert steady(_answers([0.0, 0.1, 0.2, 0.05], {0: moving}), config) == {}
    # An answer older than the window is not counted, nor its jump.
    assert 0 in steady(_answers([-0.4, *times], {0: [1.0, *moving]}), config)
    # Off, nothing is carried.
    assert steady(_answers(times, {0: moving}), PredictConfig(enabled=False)) == {}
