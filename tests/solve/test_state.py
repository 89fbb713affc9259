"""What the solver carries between frames: tracks matched to lights found anew, smoothing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lightest.solve import TrackedLight
from lightest.solve.state import SolverState, TrackConfig, match_tracks, smoothed


def _tracked(light_id: int, position, missed: int = 0) -> TrackedLight:
    position = np.array(position, dtype=np.float64)
    return TrackedLight(light_id, position, position, np.ones(4, np.float32), missed=missed)


def test_lights_found_anew_take_the_ids_of_the_nearest_tracks_within_the_gate() -> None:
    lights = [_tracked(3, [0.0, 0.0, 2.0]), _tracked(7, [1.0, 0.0, 2.0])]
    # The first lies 0.3 m from track 7, the second 0.1 m from track 3, the third 0.6 m
    # from both: beyond the 0.5 m gate.
    positions = [np.array([1.3, 0.0, 2.0]), np.array([0.0, 0.1, 2.0]), np.array([0.5, 0.0, 2.6])]
    assert match_tracks(positions, lights, TrackConfig(gate=0.5)) == {0: 7, 1: 3}
    assert match_tracks(positions, lights, TrackConfig(gate=0.2)) == {1: 3}


def test_each_track_is_matched_once_for_the_least_total_distance() -> None:
    # Greedy nearest-first would give track 1 to the first position (0.1 m) and leave the
    # second, 0.45 m from track 1 and 0.55 m from track 2, beyond a 0.5 m gate.
    lights = [_tracked(1, [0.0, 0.0, 0.0]), _tracked(2, [0.0, 0.3, 0.0])]
    positions = [np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.45, 0.0])]
    assert match_tracks(positions, lights, TrackConfig(gate=0.5)) == {0: 2, 1: 1}


def test_a_light_chosen_in_the_last_frame_has_the_moved_gate() -> None:
    lights = [_tracked(0, [0.0, 0.0, 0.0]), _tracked(1, [5.0, 0.0, 0.0], missed=2)]
    positions = [np.array([0.8, 0.0, 0.0]), np.array([5.8, 0.0, 0.0])]
    config = TrackConfig(gate=0.5, moved_gate=1.0)
    assert match_tracks(positions, lights, config) == {0: 0}
    assert match_tracks(positions, lights, TrackConfig(gate=0.5)) == {}


def test_with_a_centre_a_light_found_anew_is_matched_at_the_tracks_distance() -> None:
    # A grid pick on a shell 1 m nearer than the track, 5 cm across its ray: 1 m off in
    # space, 5 cm at the track's distance.
    centre = np.zeros(3)
    lights = [_tracked(4, [0.0, 0.0, 2.0])]
    positions = [np.array([0.025, 0.0, 1.0])]
    assert match_tracks(positions, lights, TrackConfig(gate=0.5)) == {}
    assert match_tracks(positions, lights, TrackConfig(gate=0.5), centre=centre) == {0: 4}
    # Across the ray the gate holds as before.
    across = [np.array([0.4, 0.0, 1.0])]
    assert match_tracks(across, lights, TrackConfig(gate=0.5), centre=centre) == {}


def test_nothing_to_match() -> None:
    assert match_tracks([], [_tracked(0, [0.0, 0.0, 0.0])], TrackConfig()) == {}
    assert match_tracks([np.zeros(3)], [], TrackConfig()) == {}


def test_a_jump_is_taken_at_once_and_a_small_change_blended() -> None:
    config = TrackConfig(snap_distance=0.05, smoothing=0.25)
    previous = np.array([1.0, 2.0, 3.0])
    jump = previous + np.array([0.0, 0.06, 0.0])
    np.testing.assert_array_equal(smoothed(previous, jump, config), jump)
    small = previous + np.array([0.04, 0.0, 0.0])
    np.testing.assert_allclose(smoothed(previous, small, config), [1.01, 2.0, 3.0], rtol=1e-15)
    np.testing.assert_array_equal(smoothed(previous, previous, config), previous)


def test_with_lights_replaces_those_of_the_same_ids_in_place() -> None:
    state = SolverState(lights=(_tracked(4, [0.0, 0.0, 1.0]), _tracked(9, [1.0, 0.0, 1.0])))
    moved = dataclasses.replace(state.light(4), position=np.array([0.0, 0.5, 1.0]))
    new = state.with_lights([moved])
    assert [light.id for light in new.lights] == [4, 9]
    assert new.light(4) is moved and new.light(9) is state.light(9)
    assert state.light(4).position[1] == 0.0  # the state it came from is unchanged
    assert new.index() == {4: 0, 9: 1}
    with pytest.raises(KeyError):
        state.light(5)
