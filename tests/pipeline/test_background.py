"""The solver in its own process, the frame path here: a real child process, its own EGL."""

from __future__ import annotations

import contextlib
import dataclasses
import subprocess
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from lightest.evaluate import evaluate
from lightest.interfaces import FrameRatios
from lightest.pipeline import EstimatorConfig, open_live, open_replay
from lightest.pipeline.background import (
    MIN_NOISE_ANSWERS,
    BackgroundError,
    LiveEstimator,
    Solved,
    _Held,
    _sent,
)
from lightest.pipeline.estimator import LightEstimator
from lightest.solve.align import EdgeModel, at_distance, lateral_axes
from lightest.solve.follow import Edges, Resteps
from lightest.solve.state import TrackedLight
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

#: One white light over one box at half size: three reference frames, then six static.
SCENE = PRESETS["easy"].replace(
    scale=0.5, reference_frames=3, static_frames=6, move_frames=0, switch_frames=0, dim_frames=0
)


@contextlib.contextmanager
def _live_of(root: Path) -> Iterator[tuple[LiveEstimator, list, Any]]:
    """A live estimator of the scene rendered into ``root``, its frames and intrinsics."""
    recording = write_synth(root, generate_scene(SCENE, 3), fmt="folder", progress=False)
    config = EstimatorConfig(cache_dir=root / "cache").with_budget(6)
    with open_replay(recording) as replay:
        scene, frames = replay.scene, list(replay.frames(depth=False))
        intrinsics = replay.recording.color_intrinsics
    with open_live(scene, intrinsics, config) as live:
        yield live, frames, intrinsics


@pytest.fixture(scope="module")
def live(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[LiveEstimator, Path, list, Any]]:
    """A live estimator of the scene, its recording, its frames and their intrinsics."""
    root = tmp_path_factory.mktemp("background")
    with _live_of(root) as (live, frames, intrinsics):
        yield live, root, frames, intrinsics


def test_every_frame_is_estimated_from_its_first(live: tuple) -> None:
    estimator, root, frames, _ = live
    estimates = [estimator.estimate(frame) for frame in frames]
    assert [e.frame for e in estimates] == [f.index for f in frames]
    # The first frame waited for the solver: its lights are its own.
    assert len(estimates[0].lights) == 1
    summary = evaluate(estimates, load_truth(root)).summary()
    assert summary["precision"] == summary["recall"] == 1.0
    assert summary["median_position_error_m"] < 0.05
    assert summary["intensity_mae"] < 0.05


def test_the_first_frame_is_solved_as_estimate_solves_it(live: tuple) -> None:
    served, _, frames, intrinsics = live
    served.reset()
    first = served.estimate(frames[0])
    # The unbounded solver of ``lightest estimate``, on the working samples.
    config = served.estimator.config
    unbounded = dataclasses.replace(
        config, solver=config.waited_solver, search_pool=None, search_faces=None
    )
    with LightEstimator(served.estimator.scene, intrinsics, config=unbounded) as e:
        alone = e.estimate(frames[0])
    assert len(first.lights) == len(alone.lights) == 1
    # The same solve of the same ratios (the budgeted solver's is a millimetre off here).
    error = np.linalg.norm(first.lights[0].position - alone.lights[0].position)
    assert error < 1e-6, error


def test_after_a_reset_the_next_frame_waits_for_the_solver(live: tuple) -> None:
    estimator, _, frames, _ = live
    estimator.estimate(frames[0])
    estimator.reset()
    assert estimator.solved_frame == -1
    estimate = estimator.estimate(frames[1])
    assert estimator.solved_frame == frames[1].index
    assert len(estimate.lights) == 1


def test_with_a_lag_a_run_repeats_exactly(live: tuple) -> None:
    served, _, frames, _ = live
    runs, solved = [], []
    for _ in range(2):
        estimator = LiveEstimator(served.estimator, served.background, lag=2)
        estimator.reset()
        lines, sources = [], []
        for frame in frames:
            line = estimator.estimate(frame).to_dict()
            del line["timing_ms"]
            lines.append(line)
            sources.append(estimator.solved_frame)
        runs.append(lines)
        solved.append(sources)
    assert runs[0] == runs[1]
    # Frame 0 solved at once; then frames 1, 3, 5, ... each used from two frames later on.
    first = frames[0].index
    assert solved[0] == [first, first, first, first + 1, first + 1, first + 3]


def test_a_failing_solver_is_an_error_here(live: tuple) -> None:
    estimator, _, _, _ = live
    background = estimator.background
    background.wait()  # whatever is in flight
    wrong = np.ones(7, dtype=np.float32)  # not the scene's samples
    assert background.submit(FrameRatios(wrong, None, None, None), frame=0, timestamp=0.0)
    with pytest.raises(BackgroundError, match="the solver process failed: ValueError"):
        background.wait()


def test_a_solver_that_dies_is_an_error_here(tmp_path: Path) -> None:
    with _live_of(tmp_path) as (live, frames, _):
        live.estimate(frames[0])
        live.background._process.kill()
        # Gone, not dying: a frame that fits the pipe's buffer is taken by a child that is
        # still exiting, and only a later frame would find it dead.
        live.background._process.join()
        with pytest.raises(BackgroundError, match=r"the solver process died \(exit code -9\)"):
            live.estimate(frames[1])


def test_a_solver_that_dies_as_it_starts_is_an_error_here(tmp_path: Path) -> None:
    # Spawned, the child runs the caller's main module again: one without a __main__ guard
    # makes it fail before it takes the scene (multiprocessing's own error).
    recording = write_synth(tmp_path, generate_scene(SCENE, 3), fmt="folder", progress=False)
    script = tmp_path / "unguarded.py"
    script.write_text(
        "import sys\nfrom pathlib import Path\n"
        "from lightest.pipeline import EstimatorConfig, open_live, open_replay\n"
        "with open_replay(sys.argv[1]) as replay:\n"
        "    scene, intrinsics = replay.scene, replay.recording.color_intrinsics\n"
        "config = EstimatorConfig(cache_dir=Path(sys.argv[2])).with_budget(6)\n"
        "with open_live(scene, intrinsics, config):\n"
        "    pass\n"
    )
    run = subprocess.run(
        [sys.executable, str(script), str(recording), str(tmp_path / "cache")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 1
    assert "BackgroundError: the solver process died (exit code 1)" in run.stderr


def _answer(
    frame: int, placed: dict[int, tuple[float, float]], bias: float | None = None
) -> Solved:
    """An answer whose lights (by id) sit at x = the first of ``placed`` and whose edge
    models were built at x = the second: a map and a model are those of where they were
    rendered (values drawn from it); their edges' bias is ``bias`` along each axis
    (``frame + x`` if None)."""
    lights, edges = [], {}
    for light_id, (x, built) in placed.items():
        at = np.array([x, 0.0, 2.0])
        drawn = np.random.default_rng(round(1000 * x)).random(64, dtype=np.float32)
        lights.append(TrackedLight(light_id, at, at, drawn))
        model = EdgeModel(
            np.array([built, 0.0, 2.0]),
            np.eye(3)[:2],
            np.arange(8),
            np.random.default_rng(round(1000 * built)).random((3, 8), dtype=np.float32),
            np.zeros((8, 8), dtype=np.int32),
            0.25,
        )
        edges[light_id] = Edges(model, np.full(3, frame + x if bias is None else bias))
    return Solved(0, frame, frame / 30, lights, edges)


def test_answers_leave_out_what_the_caller_holds_and_it_fills_them_back() -> None:
    sender: dict[int, tuple[bytes, bytes]] = {}
    caller = _Held()
    answers = [
        _answer(0, {0: (0.0, 0.0), 1: (1.0, 1.0)}),
        _answer(1, {0: (0.0, 0.0), 1: (1.01, 1.0)}),  # 1's map moved, not its model
        _answer(2, {1: (1.01, 1.0), 2: (2.0, 2.0)}),  # 0 gone, 2 new
        _answer(3, {0: (0.0, 0.0), 1: (1.5, 1.5), 2: (2.0, 2.0)}),  # 0 back: sent again
    ]
    sent_parts = []
    for answer in answers:
        sent = _sent(answer, sender)
        sent_parts.append((sorted(sent.maps), sorted(sent.models)))
        got = caller.solved(sent)
        assert [x.id for x in got.lights] == [x.id for x in answer.lights]
        for light, expected in zip(got.lights, answer.lights, strict=True):
            np.testing.assert_array_equal(light.fitted, expected.fitted)
            np.testing.assert_array_equal(light.visibility, expected.visibility)
        for light_id, edges in answer.edges.items():
            np.testing.assert_array_equal(got.edges[light_id].bias, edges.bias)
            np.testing.assert_array_equal(
                got.edges[light_id].model.distances, edges.model.distances
            )
    # Each answer carried only the maps and models that changed since the last one.
    assert sent_parts == [([0, 1], [0, 1]), ([1], []), ([2], [2]), ([0, 1], [0, 1])]


def test_the_bias_at_rest_is_that_of_an_answer_that_found_its_light_still(live: tuple) -> None:
    # A frame path of its own on the same estimator and solver, fed answers by hand.
    shared = live[0]
    frame_path = LiveEstimator(shared.estimator, shared.background, lag=3)
    frame_path._take(_answer(0, {0: (0.0, 0.0)}, 0.02))
    assert frame_path._rest == {}  # no answer before it to be still since
    # Three frames on, the answers have it still (1 mm in 0.1 s) and its edges say the
    # same: their bias there is the alignment's own.
    frame_path._take(_answer(3, {0: (0.001, 0.0)}, 0.021))
    np.testing.assert_array_equal(frame_path._rest[0], np.full(3, 0.021))
    # Its edges moved it on the frame path in frame 4; the answers, stalled, did not: the
    # bias on the frame of their next is their lag, and the one at rest is kept.
    frame_path._moved[0] = 4
    frame_path._take(_answer(6, {0: (0.001, 0.0)}, 0.025))
    np.testing.assert_array_equal(frame_path._rest[0], np.full(3, 0.021))
    # Stalled answers on a lamp whose edges moved on between their frames, 6 cm, without
    # moving it on the frame path: still to the answers, not at rest.
    frame_path._take(_answer(9, {0: (0.001, 0.0)}, 0.06))
    np.testing.assert_array_equal(frame_path._rest[0], np.full(3, 0.021))
    # Nor does an answer that moved it (5 cm) find it at rest; one that drops it drops it.
    frame_path._take(_answer(12, {0: (0.051, 0.0)}, 0.06))
    np.testing.assert_array_equal(frame_path._rest[0], np.full(3, 0.021))
    frame_path._take(_answer(15, {1: (1.0, 1.0)}))
    assert frame_path._rest == {}


def test_a_still_lights_dead_zone_grows_with_the_noise_of_its_edges(live: tuple) -> None:
    # Answers that have the light still (1 mm in 0.1 s), whose edges' bias on their frames
    # wanders by 1-2 cm along each axis (a soft shadow's edge in sensor noise), or by
    # 1 mm (a sharp one's).
    shared = live[0]
    follow = shared.follow
    for wander, zone in ((0.02, follow.noise_zone * 0.02 * np.sqrt(3)), (0.001, None)):
        frame_path = LiveEstimator(shared.estimator, shared.background, lag=3)
        biases = [0.0, wander, 0.0, wander, 0.5 * wander]
        for k, bias in enumerate(biases):
            frame_path._take(_answer(3 * k, {0: (0.001 * k, 0.0)}, bias))
            if k < MIN_NOISE_ANSWERS:  # too few changes to tell noise from a move
                assert frame_path._zones == {}
        if zone is None:
            assert frame_path._zones == {0: follow.dead_zone}
        else:
            assert frame_path._zones[0] == pytest.approx(zone)
            assert zone > 3 * follow.dead_zone


def test_a_lamp_the_solver_tracks_anew_where_it_jumped_keeps_its_id(live: tuple) -> None:
    # The frame path found light 0 jumped to x = 2 in frame 4. The solver, whose track
    # gate the jump passed, answers for frame 5 with a new light 5 there, and keeps its
    # own light 0 where the lamp was (a faint fit). The lamp is reported as 0 from then
    # on, the old track as 5; a light new to the solver away from any found one keeps its.
    shared = live[0]
    frame_path = LiveEstimator(shared.estimator, shared.background, lag=3)
    frame_path._take(_answer(0, {0: (0.0, 0.0), 1: (3.0, 3.0)}))
    jumped = _answer(4, {0: (2.0, 2.0)}).lights[0]
    frame_path._found = {0: (4, jumped)}
    frame_path._take(_answer(5, {0: (0.1, 0.0), 1: (3.0, 3.0), 5: (2.02, 2.0)}))
    reported = {x.id: x.position[0] for x in frame_path._lights or []}
    assert reported == {0: 2.02, 1: 3.0, 5: 0.1}
    assert sorted(frame_path._edges) == [0, 1, 5]
    # Later answers keep the names; a light born elsewhere is new.
    frame_path._take(_answer(8, {0: (0.1, 0.0), 5: (2.0, 2.0), 6: (4.0, 4.0)}))
    reported = {x.id: x.position[0] for x in frame_path._lights or []}
    assert reported == {0: 2.0, 5: 0.1, 6: 4.0}
    # With the old track retired, the lamp is still 0.
    frame_path._take(_answer(11, {5: (2.0, 2.0)}))
    assert [x.id for x in frame_path._lights or []] == [0]


def _lit_by(solver: Any, positions: list[np.ndarray], size: int, seed: int) -> np.ndarray:
    """A (size,) ratio map of lights at ``positions`` (a share of 0.4 each), sensor noise."""
    shadows = np.zeros(size)
    for position in positions:
        shadows += 1.0 - solver.render(position[None])[0]
    noise = np.random.default_rng(seed).normal(0.0, 0.005, size)
    return (1.0 - 0.4 * shadows + noise).astype(np.float32)


def _across(light: np.ndarray, centre: np.ndarray, move: float) -> np.ndarray:
    """``light`` moved ``move`` (m) across its ray from ``centre``, at its distance."""
    moved = light + move * lateral_axes(light, centre)[0]
    return at_distance(moved, centre, np.linalg.norm(light - centre))


def _scene_light(live: tuple) -> tuple[LiveEstimator, Any, TrackedLight]:
    """A frame path of its own on the live estimator's estimator and solver, the solver,
    and the recording's light as a track of id 7."""
    shared, root = live[0], live[1]
    frame_path = LiveEstimator(shared.estimator, shared.background, discovery=shared.discovery)
    solver = frame_path.estimator.solver
    light = np.asarray(load_truth(root).frames[-1].lights[0].position, dtype=np.float64)
    return frame_path, solver, _track(solver, 7, light)


def _track(solver: Any, light_id: int, position: np.ndarray) -> TrackedLight:
    return TrackedLight(light_id, position, position, solver.render(position[None])[0])


def test_a_new_shadow_of_no_light_is_the_one_lost_last(live: tuple) -> None:
    # A lamp carried fast that the answers lost (its shadow left its map): a new shadow
    # that none of the lights casts is its, at its distance, on the shadow's edges.
    frame_path, solver, light = _scene_light(live)
    centre, size = solver.centre, light.visibility.size
    lost = {
        k: _track(solver, k, _across(light.position, centre, move))
        for k, move in ((3, -0.3), (4, 0.3))
    }
    frame_path._gone = {3: (10, lost[3]), 4: (12, lost[4])}
    now = _across(light.position, centre, 0.05)
    direction = (now - centre) / np.linalg.norm(now - centre)
    delta = _lit_by(solver, [now], size, 4)
    blocks = (
        frame_path.discovery.blocks(delta),
        frame_path.discovery.blocks(_lit_by(solver, [], size, 5)),
    )
    assert frame_path._lost_found(direction, [], np.zeros((0, 3)), blocks, delta, 20, Resteps(1))
    assert set(frame_path._found) == {4}
    assert np.linalg.norm(frame_path._found[4][1].position - now) < 0.03
    # Near a light the frame path holds, it is that light's (a faint one brightening).
    frame_path._found = {}
    near = [_track(solver, 3, now)]
    rays = np.array([now - centre])
    assert not frame_path._lost_found(direction, near, rays, blocks, delta, 20, Resteps(1))
