"""Lights carried on at their velocity between a late solver's answers."""

from __future__ import annotations

import numpy as np

from lightest.solve import TrackedLight
from lightest.solve.predict import Answer, PredictConfig, predicted, still, velocities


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
