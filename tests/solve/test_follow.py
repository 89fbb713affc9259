"""Following a light across the ray from the frame's shadow edges: without a render, but
for a moving light predicted past the edges at hand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lightest.solve import LightSolver, TrackedLight
from lightest.solve.align import AlignConfig, edge_maps, edge_model, edge_move, lateral_axes
from lightest.solve.follow import FollowConfig, answer_edges, follow


def _lateral_error(position: np.ndarray, light: np.ndarray) -> float:
    """Distance (m) of ``position`` from the ray through ``light`` from the origin."""
    ray = light / np.linalg.norm(light)
    off = position - light
    return float(np.linalg.norm(off - (off @ ray) * ray))


def _tracked(scene, light_id: int, position: np.ndarray) -> TrackedLight:
    visibility = scene.maps(position[None])[0].astype(np.float32)
    return TrackedLight(light_id, position.copy(), position.copy(), visibility)


def _share(delta: np.ndarray, visibility: np.ndarray) -> float:
    """The share of one light of map ``visibility`` in a least-squares fit of the ratio map
    ``delta`` by the ambient and that light (``1 - s + s v``) over its known samples."""
    known = np.isfinite(delta)
    design = np.stack([np.ones(known.sum()), visibility[known] - 1.0], axis=1)
    return float(np.linalg.lstsq(design, delta[known], rcond=None)[0][1])


def _answered(scene, truth, seed: int, off: np.ndarray | None = None):
    """A solver's answer of one light (``off`` its true place by that much) on a frame of
    it, with the answer's edges: the solver, the true light, the answer, its edges and the
    noise's generator."""
    rng = np.random.default_rng(seed)
    light = truth.light_at(2.0, 60, 30)
    solver = LightSolver(scene.bank, scene.render, centre=np.zeros(3), grid=scene.grid)
    answered = [_tracked(scene, 0, light if off is None else light + off)]
    delta = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
    return solver, light, answered, answer_edges(solver, answered, delta, {}, FollowConfig()), rng


@pytest.mark.parametrize("move", [0.04, 0.08, 0.15, 0.25])
def test_one_step_off_the_answers_map_finds_where_the_light_went(scene, truth, move) -> None:
    rng = np.random.default_rng(3)
    start = truth.light_at(2.0, 60, 30)
    axes = lateral_axes(start, np.zeros(3))
    # A lamp carried at 1 m/s for 2.4-7.5 frames at 30 frames/s, across its ray.
    now = start + move * (0.8 * axes[0] + 0.6 * axes[1])
    delta = truth.ratio_map(scene.maps(now[None]), [0.4], rng)
    config = FollowConfig().align(AlignConfig())
    axes, off = edge_maps(start, np.zeros(3), config.offset)
    maps = scene.render(np.concatenate([start[None], off]))
    model = edge_model(start, axes, maps, scene.grid, config)
    regions = np.where(scene.grid.interior(2), 0, -1)
    step, count, _ = edge_move(model, delta, regions=regions, config=config)
    assert count > 200
    # Half a sample of edge is ~2 cm of lateral error (see test_align.py). One step on maps
    # linearised at the start falls short of a long move, whose edges left the maps' band:
    # it halves the error at least.
    assert _lateral_error(start + step, now) < max(0.02, 0.5 * move)


def test_a_still_light_keeps_its_answer_and_a_moving_one_is_followed(scene, truth) -> None:
    # The answer's map is 2.5 cm off its light: the edges on the answer's own frame say so,
    # and a still light must not be moved by that bias.
    axes = lateral_axes(truth.light_at(2.0, 60, 30), np.zeros(3))
    solver, light, answered, edges, rng = _answered(scene, truth, 4, 0.025 * axes[0])
    assert edges[0].bias is not None and np.linalg.norm(edges[0].bias) > 0.01
    later = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
    kept = follow(solver, answered, answered, edges, later, set(), FollowConfig())
    np.testing.assert_array_equal(kept[0].position, answered[0].position)
    # Moved 12 cm since: a light the answers had moving goes where its edges put it, one
    # they had still by how far its edges moved since (keeping its answer's 2.5 cm). One
    # step at least halves the error (see above).
    moved = light + 0.12 * axes[1]
    frame = truth.ratio_map(scene.maps(moved[None]), [0.4], rng)
    before = _lateral_error(answered[0].position, moved)
    for moving, kept_off in ((set(), 0.025), ({0}, 0.0)):
        found = follow(solver, answered, answered, edges, frame, moving, FollowConfig())
        assert _lateral_error(found[0].position, moved) < 0.5 * 0.12 + kept_off < before
    # A still light whose edges wander by more than that from frame to frame keeps its
    # answer: its dead zone is what its edges' noise asks.
    zones = {0: 0.2}
    kept = follow(solver, answered, answered, edges, frame, set(), FollowConfig(), zones=zones)
    np.testing.assert_array_equal(kept[0].position, answered[0].position)


def test_a_light_found_elsewhere_since_its_answer_is_left_alone(scene, truth) -> None:
    solver, _, answered, edges, rng = _answered(scene, truth, 5)
    elsewhere = [_tracked(scene, 0, truth.light_at(2.0, 50, 200))]
    frame = truth.ratio_map(scene.maps(elsewhere[0].position[None]), [0.4], rng)
    out = follow(solver, answered, elsewhere, edges, frame, {0}, FollowConfig())
    assert out[0] is elsewhere[0]


def test_a_light_whose_shadow_left_its_edges_stays_where_it_was(scene, truth) -> None:
    # A jump of 60 degrees in azimuth takes the shadow far from the band the answer's edge
    # model covers: too few edges there to move it by (the discovery's, then).
    solver, _, answered, edges, rng = _answered(scene, truth, 6)
    jumped = truth.light_at(2.0, 60, 90)
    frame = truth.ratio_map(scene.maps(jumped[None]), [0.4], rng)
    out = follow(solver, answered, answered, edges, frame, set(), FollowConfig())
    np.testing.assert_array_equal(out[0].position, answered[0].position)


def test_a_light_its_answers_left_behind_is_followed_off_its_bias_at_rest(scene, truth) -> None:
    # An answer at its light: the bias its edges have there is the alignment's own.
    solver, light, answered, at_rest, rng = _answered(scene, truth, 7)
    # The light then moved on 8 cm, and the answers did not move it: the bias on the frame
    # of their last is mostly that lag. Taken off as the alignment's, most of the lag stays
    # in the follow; the bias at rest leaves it out.
    axes = lateral_axes(light, np.zeros(3))
    gone = light + 0.08 * axes[0]
    lagged = truth.ratio_map(scene.maps(gone[None]), [0.4], rng)
    edges = answer_edges(solver, answered, lagged, {}, FollowConfig())
    now = gone + 0.06 * axes[0]
    frame = truth.ratio_map(scene.maps(now[None]), [0.4], rng)
    lagging = follow(solver, answered, answered, edges, frame, set(), FollowConfig())
    rest = {0: at_rest[0].bias}
    resting = follow(solver, answered, answered, edges, frame, set(), FollowConfig(), rest)
    lag_error = _lateral_error(lagging[0].position, now)
    assert lag_error > 0.05
    assert _lateral_error(resting[0].position, now) < 0.5 * lag_error


def test_a_light_whose_shadow_falls_in_anothers_is_followed_on_its_edges_there(
    scene, truth
) -> None:
    # A nearer light's shadow covers all of the moving one's: its edges are then measured
    # against the lit level inside that shadow. Measured only where no other light shadows
    # (as before), it had no edge, and it stayed behind (the motion suite's three-light
    # seeds; on tuning-side 117-1 the cover was a faint light's).
    solver, light, answered, _, rng = _answered(scene, truth, 8)
    near = truth.light_at(1.2, 55, 35)
    answered = [answered[0], _tracked(scene, 1, near)]
    shadow = answered[0].visibility < 0.5
    assert (solver.regions(answered, 0)[shadow] == 0).mean() < 0.05  # none alone
    both = np.stack([light, near])
    delta = truth.ratio_map(scene.maps(both), [0.35, 0.25], rng)
    edges = answer_edges(solver, answered, delta, {}, FollowConfig())
    moved = light + 0.1 * lateral_axes(light, np.zeros(3))[0]
    frame = truth.ratio_map(scene.maps(np.stack([moved, near])), [0.35, 0.25], rng)
    out = follow(solver, answered, answered, edges, frame, {0}, FollowConfig())
    assert _lateral_error(out[0].position, moved) < 0.5 * 0.1


def test_a_faint_light_casts_no_shadow_that_hides_the_others_edges(scene, truth) -> None:
    # The answers keep a light the selection chose whose shadow the frame does not show
    # (its share is under the reported one): its map must not cut up the others' regions.
    solver, light, answered, _, rng = _answered(scene, truth, 9)
    answered = [answered[0], _tracked(scene, 1, truth.light_at(1.2, 55, 35))]
    delta = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
    casting = solver.casting(answered, delta)
    np.testing.assert_array_equal(casting, [True, False])
    np.testing.assert_array_equal(solver.regions(answered, 0, casting) >= 0, scene.grid.interior(2))


def test_a_moving_light_past_its_answers_edges_is_followed_on_edges_built_ahead(
    scene, truth
) -> None:
    # At 1 m/s a lamp is 20 cm past its answer a few frames on, and its shadow has left
    # the band of the answer's edges. Predicted 15 cm on, its edges are built there.
    solver, light, answered, edges, rng = _answered(scene, truth, 10)
    axes = lateral_axes(light, np.zeros(3))
    now = light + 0.2 * axes[0]
    frame = truth.ratio_map(scene.maps(now[None]), [0.4], rng)
    predicted = [dataclasses.replace(answered[0], position=light + 0.15 * axes[0])]
    built: dict = {}
    out = follow(solver, answered, predicted, edges, frame, {0}, FollowConfig(), built=built)
    assert set(built) == {0}
    assert _lateral_error(out[0].position, now) < 0.5 * _lateral_error(predicted[0].position, now)
    # Its intensity is fitted on the map its edges were built with, 15 cm on, which casts
    # the frame's shadow where the answer's 20 cm back does not: the share of 0.4 it has.
    np.testing.assert_array_equal(out[0].fitted, built[0].position)
    np.testing.assert_array_equal(
        out[0].visibility, _tracked(scene, 0, built[0].position).visibility
    )
    shares = [_share(frame, x.visibility) for x in (answered[0], out[0])]
    assert abs(shares[1] - 0.4) < 0.05 < abs(shares[0] - 0.4)
    # Predicted within `relinearise` of them, and a step short of `restep`, the edges at
    # hand serve: no render.
    near = [dataclasses.replace(answered[0], position=light + 0.03 * axes[0])]
    close = truth.ratio_map(scene.maps((light + 0.05 * axes[0])[None]), [0.4], rng)
    built = {}
    follow(solver, answered, near, edges, close, {0}, FollowConfig(), built=built)
    assert built == {}


def test_a_lamp_moved_past_its_edges_reach_in_a_frame_is_followed_there_on_edges_built_anew(
    scene, truth
) -> None:
    # 25 cm across the ray since its answer, in a frame (a lamp carried fast, or one that
    # jumped and was taken for moving): one step on the answer's edges falls short, its
    # linearisation failing, and while the frame holds the light would stay part way.
    # Steps on edges built where each put it go the rest, at the distance it was predicted.
    solver, light, answered, edges, rng = _answered(scene, truth, 11)
    now = light + 0.25 * lateral_axes(light, np.zeros(3))[1]
    frame = truth.ratio_map(scene.maps(now[None]), [0.4], rng)
    one = follow(solver, answered, answered, edges, frame, {0}, FollowConfig(resteps=0))
    built: dict = {}
    out = follow(solver, answered, answered, edges, frame, {0}, FollowConfig(), built=built)
    assert _lateral_error(one[0].position, now) > 0.1
    assert _lateral_error(out[0].position, now) < 0.04
    assert np.linalg.norm(out[0].position) == pytest.approx(np.linalg.norm(light), rel=1e-9)
    # The edges last built are kept for the next frame.
    assert set(built) == {0}


@pytest.mark.parametrize(("distance", "intensity"), [(2.0, 0.4), (3.0, 0.1)])
def test_an_edge_steps_standard_error_is_its_scatter_over_frames(
    scene, truth, distance, intensity
) -> None:
    # A near, bright lamp's shadow edges place it to millimetres; a far, faint one's, to
    # centimetres. The step's standard error says which, from one frame.
    rng = np.random.default_rng(11)
    light = truth.light_at(distance, 60, 30)
    config = FollowConfig().align(AlignConfig())
    axes, off = edge_maps(light, np.zeros(3), config.offset)
    maps = scene.render(np.concatenate([light[None], off]))
    model = edge_model(light, axes, maps, scene.grid, config)
    regions = np.where(scene.grid.interior(2), 0, -1)
    steps = [
        edge_move(
            model, truth.ratio_map(maps[:1], [intensity], rng), regions=regions, config=config
        )
        for _ in range(24)
    ]
    moves = np.array([step.move for step in steps])
    scatter = float(np.sqrt(np.mean(np.sum((moves - moves.mean(axis=0)) ** 2, axis=1))))
    error = float(np.median([step.error for step in steps]))
    assert 0.5 * error < scatter < 2.0 * error


def test_a_still_light_whose_few_edges_wander_is_not_moved_by_them(scene, truth) -> None:
    # A far, faint lamp on a sparse map (four samples in five unknown): some 40 edges, which
    # place it 3-4 cm apart from frame to frame, past the dead zone, before its answers
    # could tell that noise. A move within three standard errors of the step is the edges'.
    rng = np.random.default_rng(12)
    light = truth.light_at(3.0, 60, 30)
    solver = LightSolver(scene.bank, scene.render, centre=np.zeros(3), grid=scene.grid)
    answered = [_tracked(scene, 0, light)]
    maps = scene.maps(light[None])
    frames = [truth.ratio_map(maps, [0.15], rng, noise=0.04, unknown=0.8) for _ in range(13)]
    edges = answer_edges(solver, answered, frames[0], {}, FollowConfig())
    assert edges[0].bias is not None

    def moved(config: FollowConfig) -> int:
        followed = [follow(solver, answered, answered, edges, f, set(), config) for f in frames[1:]]
        return sum(not np.array_equal(x[0].position, light) for x in followed)

    assert moved(FollowConfig(significance=0.0)) >= 4
    assert moved(FollowConfig()) == 0
