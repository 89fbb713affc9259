"""The frame path's bank of directions on a rendered recording: where a light that jumped
went, and that neither a static frame nor a light moving on between frames is a jump."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from lightest.pipeline import EstimatorConfig, open_live, open_replay
from lightest.pipeline.estimator import LightEstimator
from lightest.solve.align import lateral_axes
from lightest.solve.discover import DiscoverConfig
from lightest.solve.follow import FollowConfig, Resteps, placed
from lightest.solve.state import TrackedLight
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

#: One light over two occluders (the motion bench's first configuration), moving 0.65 m in
#: 20 frames, then back home at once.
SCENE = PRESETS["default"].replace(
    lights=1,
    occluders=2,
    reference_frames=3,
    static_frames=3,
    move_frames=20,
    switch_frames=3,
    dim_frames=0,
    move_speed_mps=1.0,
)


@pytest.fixture(scope="module")
def jump(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """The estimator of the recording with its discovery, the frames and the truth."""
    root = tmp_path_factory.mktemp("discover")
    recording = write_synth(root, generate_scene(SCENE, 4), fmt="folder", progress=False)
    config = EstimatorConfig(cache_dir=root / "cache").with_budget(6)
    with open_replay(recording) as replay:
        scene, frames = replay.scene, {f.index: f for f in replay.frames(depth=False)}
        intrinsics = replay.recording.color_intrinsics
    with LightEstimator(scene, intrinsics, config=config) as estimator:
        yield {
            "estimator": estimator,
            "discovery": estimator.discovery(),
            "frames": frames,
            "truth": load_truth(root),
            "live": (scene, intrinsics, config),
        }


def _ratio(jump: dict[str, Any], index: int) -> np.ndarray:
    ratios = jump["estimator"].sample_ratios(jump["frames"][index].color)
    return jump["discovery"].blocks(ratios.delta)


def _light(jump: dict[str, Any], index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The block visibility (B, 1) of the light where it truly is in frame ``index``, its
    direction (1, 3) from the centre and its share (1,) then."""
    position = np.asarray(jump["truth"].frames[index].lights[0].position, dtype=np.float64)
    visibility = jump["estimator"].solver.render(position[None])[0].astype(np.float32)
    discovery = jump["discovery"]
    share = jump["truth"].frames[index].lights[0].intensity
    return discovery.lit([visibility]), (position - discovery.bank.centre)[None], np.array([share])


def _angle(direction: np.ndarray, ray: np.ndarray) -> float:
    cosine = direction @ ray / np.linalg.norm(ray)
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))


def test_a_jumped_light_is_found_in_its_new_direction(jump: dict[str, Any]) -> None:
    truth, discovery = jump["truth"], jump["discovery"]
    home = next(s for s in truth.segments if s.name == "switch").start
    before = home - 1
    found = discovery.jumped(_ratio(jump, home), _ratio(jump, before), *_light(jump, before))
    assert found is not None
    assert found.light == 0
    ray = np.asarray(truth.frames[home].lights[0].position) - discovery.bank.centre
    old = np.asarray(truth.frames[before].lights[0].position) - discovery.bank.centre
    # The bank's directions lie about 2 degrees apart (4096 over the sky above the plane):
    # within two of them.
    assert _angle(found.direction, ray) < 4.0 < 10.0 < _angle(found.direction, old)


def test_the_aims_shadows_are_the_banks_blocks(jump: dict[str, Any]) -> None:
    # Drawn on two by two samples a block, where the bank's are on four by four: the same
    # blocks, in the same order, the same shadows but for their edges' sampling.
    estimator, bank = jump["estimator"], jump["discovery"].bank
    aiming = estimator.discovery(DiscoverConfig(aim_degrees=(8.0, 2.5)))
    radius = float(np.median(np.linalg.norm(estimator.bank.positions - bank.centre, axis=1)))
    picked = np.arange(0, len(bank.directions), 512)
    drawn = aiming.shadows(bank.centre + radius * bank.directions[picked])
    assert drawn.shape == bank.by_block[:, picked].shape
    assert np.abs(drawn - bank.by_block[:, picked]).mean() < 0.02
    assert np.corrcoef(drawn.ravel(), bank.by_block[:, picked].ravel())[0, 1] > 0.95


def _jump_home(jump: dict[str, Any]) -> tuple[Any, np.ndarray, list[TrackedLight], np.ndarray]:
    """The solver, where the light jumped home to, the light where it was the frame before
    (a track of id 0), and the ratio map of the jump's frame."""
    truth, solver = jump["truth"], jump["estimator"].solver
    home = next(s for s in truth.segments if s.name == "switch").start
    position = np.asarray(truth.frames[home].lights[0].position, dtype=np.float64)
    old = np.asarray(truth.frames[home - 1].lights[0].position, dtype=np.float64)
    lights = [TrackedLight(0, old, old, solver.render(old[None])[0].astype(np.float32))]
    delta = jump["estimator"].sample_ratios(jump["frames"][home].color).delta
    return solver, position, lights, delta


def test_a_coarse_direction_is_placed_on_the_frames_shadow_edges(jump: dict[str, Any]) -> None:
    # A bank's direction is a degree or two off the light's, and its shadow maps are at
    # the bank's radius: 3 degrees off, each way across the ray, the edges' step more than
    # halves the error (on this scene, to 1-3 cm).
    solver, position, lights, delta = _jump_home(jump)
    off = np.radians(3.0) * np.linalg.norm(position - solver.centre)
    for axis in (*lateral_axes(position, solver.centre), *-lateral_axes(position, solver.centre)):
        coarse = position + off * axis
        placement = placed(solver, lights, 0, coarse, delta, FollowConfig())
        at = placement.position
        assert np.linalg.norm(at - position) < 0.5 * np.linalg.norm(coarse - position)
        own = solver.render(at[None])[0].astype(np.float32)
        assert np.array_equal(placement.visibility(solver, at), own)
        # Its edges' map is the one they were built at, this one or the last step's start.
        near = solver.render(placement.near_at[None])[0].astype(np.float32)
        assert np.array_equal(placement.near, near)


def test_past_its_frames_deadline_a_coarse_direction_is_not_placed(jump: dict[str, Any]) -> None:
    # A frame that got little of the CPU (serve's deadline passed) starts no placement: the
    # light stays where the bank put it, with its map there, and the re-step is left.
    solver, position, lights, delta = _jump_home(jump)
    off = np.radians(3.0) * np.linalg.norm(position - solver.centre)
    coarse = position + off * lateral_axes(position, solver.centre)[0]
    late = Resteps(1, deadline=time.perf_counter())
    placement = placed(solver, lights, 0, coarse, delta, FollowConfig(), resteps=late)
    np.testing.assert_array_equal(placement.position, coarse)
    assert placement.late
    own = solver.render(coarse[None])[0].astype(np.float32)
    assert np.array_equal(placement.visibility(solver, coarse), own)
    assert late.left == 1
    # With time left, the same call places it.
    in_time = Resteps(1, deadline=time.perf_counter() + 600.0)
    placement = placed(solver, lights, 0, coarse, delta, FollowConfig(), resteps=in_time)
    assert not placement.late
    assert np.linalg.norm(placement.position - position) < 0.5 * off


def test_a_static_frame_and_a_light_moving_on_start_no_jump(jump: dict[str, Any]) -> None:
    truth, discovery = jump["truth"], jump["discovery"]
    static = next(s for s in truth.segments if s.name == "static")
    move = next(s for s in truth.segments if s.name == "move")
    for first in (static.start, (move.start + move.stop) // 2):
        second = first + 1
        found = discovery.jumped(_ratio(jump, second), _ratio(jump, first), *_light(jump, first))
        assert found is None, first


def test_the_frame_path_reports_a_jump_in_its_own_frame(jump: dict[str, Any]) -> None:
    # The solver's answers three frames late, as `lightest estimate --lag 3` uses them.
    truth, frames = jump["truth"], jump["frames"]
    home = next(s for s in truth.segments if s.name == "switch").start
    with open_live(*jump["live"], lag=3) as live:
        estimates = [live.estimate(frames[index]) for index in sorted(frames) if index <= home]
    assert live.solved_frame < home
    position = np.asarray(truth.frames[home].lights[0].position)
    jumped = np.linalg.norm(position - np.asarray(truth.frames[home - 1].lights[0].position))
    errors = [np.linalg.norm(light.position - position) for light in estimates[-1].lights]
    assert jumped > 0.3
    assert min(errors, default=np.inf) < 0.15


def test_past_its_deadline_a_frame_reports_a_jump_unplaced_and_the_next_places_it(
    jump: dict[str, Any],
) -> None:
    # A deadline at each frame's start: no placement on the edges, no shading distance.
    # The frame path finds the moving light jumped once (frame 11 of seed 4): it is
    # reported in its frame in one of the bank's directions (about 2 degrees apart) at the
    # distance it had, 16 cm off, where without the deadline a placement moves it off them.
    # The next frame, with time, places it on its own edges.
    truth, frames = jump["truth"], jump["frames"]
    home = next(s for s in truth.segments if s.name == "switch").start

    def error(light: TrackedLight, index: int) -> float:
        return float(np.linalg.norm(light.position - truth.frames[index].lights[0].position))

    with open_live(*jump["live"], lag=3) as live:
        live.refined_by_ms = 0.0
        bank = live.discovery.bank
        found: tuple[int, TrackedLight] | None = None
        for index in sorted(frames):
            if index >= home - 1:
                break
            for light in live.estimate(frames[index]).lights:
                ray = light.position - bank.centre
                if (bank.directions @ ray).max() > (1.0 - 1e-9) * np.linalg.norm(ray):
                    found = (index, light)
            if found is not None:
                break
        assert found is not None
        index, light = found
        assert error(light, index) < 0.25
        live.refined_by_ms = None
        after = {x.id: x for x in live.estimate(frames[index + 1]).lights}
        assert live.solved_frame < index  # not the solver's answer
    placed = after[light.id]
    ray = placed.position - bank.centre
    assert (bank.directions @ ray).max() < (1.0 - 1e-6) * np.linalg.norm(ray)
    assert error(placed, index + 1) < 0.5 * error(light, index)


#: Two lights, the second switched off for a third of the switch segment (12 frames, as in
#: the motion bench) and back on; on seed 4 the solver's answers drop it meanwhile.
SWITCHED = SCENE.replace(lights=2, move_frames=3, switch_frames=36, move_speed_mps=0.3)


def test_a_light_switched_back_on_is_reported_in_its_frame_with_its_id(tmp_path: Path) -> None:
    root = tmp_path
    recording = write_synth(root, generate_scene(SWITCHED, 4), fmt="folder", progress=False)
    truth = load_truth(root)
    switch = next(s for s in truth.segments if s.name == "switch")
    states = [truth.frames[k].lights[switch.light] for k in range(switch.start, switch.stop)]
    out = switch.start + next(k for k, state in enumerate(states) if not state.on)
    back = out + next(k for k, state in enumerate(states[out - switch.start :]) if state.on)
    config = EstimatorConfig(cache_dir=root / "cache").with_budget(6)
    with open_replay(recording) as replay:
        scene, frames = replay.scene, list(replay.frames(depth=False))
        intrinsics = replay.recording.color_intrinsics
    with open_live(scene, intrinsics, config, lag=3) as live:
        estimates = {f.index: live.estimate(f) for f in frames if f.index <= back}
    assert live.solved_frame < back  # the solver has not seen it back

    def near(index: int) -> list[tuple[int, float]]:
        position = np.asarray(truth.frames[index].lights[switch.light].position)
        return [
            (x.id, float(np.linalg.norm(x.position - position))) for x in estimates[index].lights
        ]

    before = [(i, d) for i, d in near(out - 1) if d < 0.1]
    assert len(before) == 1
    assert not [d for _, d in near(back - 1) if d < 0.1]  # out
    returned = [(i, d) for i, d in near(back) if d < 0.1]
    assert len(returned) == 1, "not reported in the frame it came back on"
    assert returned[0][0] == before[0][0]  # its id
    assert returned[0][1] < before[0][1] + 0.01
