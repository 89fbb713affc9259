"""The motion suite's metrics, exactly, on estimates made from a small recording's truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightest.bench.motion import moving_light
from lightest.interfaces import Light, LightEstimate
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth


@pytest.fixture(scope="module")
def truth(tmp_path_factory):
    """A 160x120 recording of two lights, the first moving at 0.5 m/s for six frames."""
    config = PRESETS["default"].replace(
        scale=0.25,
        reference_frames=2,
        static_frames=2,
        move_frames=6,
        switch_frames=9,
        dim_frames=0,
        move_speed_mps=0.5,
    )
    out = tmp_path_factory.mktemp("motion")
    write_synth(out, generate_scene(config, 4), fmt="folder", progress=False)
    return load_truth(out)


def _estimates(truth, offset, ids=lambda frame: 7) -> list[LightEstimate]:
    """An estimate per frame: each light that is on, the mover ``offset(frame)`` (3,) off."""
    move = next(s for s in truth.segments if s.name == "move")
    out = []
    for state in truth.frames:
        lights = []
        for light in state.lights:
            if not light.on:
                continue
            position = np.asarray(light.position, dtype=np.float64)
            light_id = light.id + 100
            if light.id == move.light:
                position, light_id = position + offset(state.index), ids(state.index)
            lights.append(Light(light_id, position, 0.3, np.ones(3), math.nan, 0.9))
        out.append(LightEstimate(state.index, state.timestamp, tuple(lights), 0.3, np.ones(3)))
    return out


def test_exact_estimates(truth) -> None:
    motion = moving_light(_estimates(truth, lambda frame: np.zeros(3)), truth)
    assert motion.errors == (0.0,) * 6
    assert (motion.id_changes, motion.found, motion.first_error) == (0, 1.0, 0.0)
    assert (motion.reported_after, motion.reported_error) == (0, 0.0)
    assert motion.settle_frames == 0


def test_errors_ids_and_settling(truth) -> None:
    switch = next(s for s in truth.segments if s.name == "switch")

    # 3 cm off everywhere, 20 cm off in the first two frames back home (17 cm from where
    # it settles); a new id every other frame while it moves.
    def offset(frame: int) -> np.ndarray:
        return np.array([0.0, 0.0, 0.2 if switch.start <= frame < switch.start + 2 else 0.03])

    motion = moving_light(_estimates(truth, offset, ids=lambda frame: frame // 2), truth)
    np.testing.assert_allclose(motion.errors, 0.03)
    assert motion.id_changes == 2  # moving in frames 4-9: ids 2, 2, 3, 3, 4, 4
    assert motion.first_error == pytest.approx(0.2)
    assert (motion.reported_after, motion.reported_error) == (0, pytest.approx(0.2))
    assert motion.settle_frames == 2


def test_a_jump_reported_late(truth) -> None:
    switch = next(s for s in truth.segments if s.name == "switch")

    # Back home, the first two frames still show the mover where it was (a metre off, beyond
    # the gate); the third 10 cm off, then 1 cm off.
    def offset(frame: int) -> np.ndarray:
        away = frame - switch.start
        return np.array([0.0, 0.0, 1.0 if away < 2 else 0.1 if away == 2 else 0.01])

    motion = moving_light(_estimates(truth, offset), truth)
    assert motion.first_error == np.inf
    assert motion.reported_after == 2
    assert motion.reported_error == pytest.approx(0.1)
