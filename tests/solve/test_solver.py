"""End to end on synthetic ratio maps: accuracy, refinement, color, tracking, timing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from lightest.color import LUMINANCE_WEIGHTS, cct_to_rgb
from lightest.interfaces import FrameRatios
from lightest.solve import LightSolver, SelectConfig, SolverConfig, TrackedLight
from lightest.solve.align import AlignConfig
from lightest.solve.drift import DriftConfig
from lightest.solve.intensities import IntensityConfig
from lightest.solve.refine import RefineConfig
from lightest.solve.solver import BudgetConfig
from lightest.solve.state import SolverState, TrackConfig

#: Every refinement run to its end in the frame it is due in (the paper's solver, and the
#: figures these tests hold it to); the bounded budget has tests of its own below.
UNBOUNDED = SolverConfig(
    select=SelectConfig(threshold=0.3), refine=RefineConfig(min_step=0.004, max_rounds=24)
)


def _random_lights(rng: np.random.Generator, truth, k: int) -> tuple[np.ndarray, np.ndarray]:
    """k lights 1.2-3 m from the centre, 35-75 degrees up, spread in azimuth."""
    azimuth = rng.uniform(0, 360) + np.arange(k) * 360 / k + rng.uniform(-30, 30, k)
    lights = np.stack(
        [truth.light_at(rng.uniform(1.2, 3.0), rng.uniform(35, 75), a) for a in azimuth]
    )
    intensities = rng.uniform(0.15, 0.5, k)
    return lights, intensities * min(1.0, 0.85 / intensities.sum())


def _match(estimate, lights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matching with a 0.5 m gate: (estimate index, truth index) pairs."""
    found = np.array([light.position for light in estimate.lights]).reshape(-1, 3)
    cost = np.linalg.norm(found[:, None] - lights[None], axis=2)
    rows, cols = linear_sum_assignment(cost)
    ok = cost[rows, cols] <= 0.5
    return rows[ok], cols[ok]


def test_accuracy_on_random_scenes(scene, truth) -> None:
    rng = np.random.default_rng(1)
    errors, intensity_errors, ambient_errors = [], [], []
    found = expected = correct = 0
    for _ in range(10):
        lights, intensities = _random_lights(rng, truth, int(rng.integers(1, 4)))
        delta = truth.ratio_map(scene.maps(lights), intensities, rng)
        solver = LightSolver(scene.bank, scene.render, config=UNBOUNDED)
        estimate = solver.step(FrameRatios(delta), frame=0, timestamp=0.0)
        rows, cols = _match(estimate, lights)
        found, expected, correct = (
            found + len(estimate.lights),
            expected + len(lights),
            correct + len(rows),
        )
        for r, c in zip(rows, cols, strict=True):
            errors.append(np.linalg.norm(estimate.lights[r].position - lights[c]))
            intensity_errors.append(abs(estimate.lights[r].intensity - intensities[c]))
        ambient_errors.append(abs(estimate.ambient - (1 - intensities.sum())))
    assert correct / found >= 0.95 and correct / expected >= 0.95
    assert np.median(errors) <= 0.05
    assert np.mean(intensity_errors) <= 0.05 and np.mean(ambient_errors) <= 0.05


def test_tinted_light_colors(scene, truth) -> None:
    rng = np.random.default_rng(2)
    errors = []
    for warm, cool in [(2700, 6500), (3000, 5000), (4000, 6500), (3500, 2700)]:
        lights = np.stack([truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)])
        intensities = np.array([0.35, 0.3])
        colors = np.stack([cct_to_rgb(warm), cct_to_rgb(cool)])
        maps = scene.maps(lights)
        delta_rgb, lit = truth.ratio_map_rgb(maps, intensities, colors, cct_to_rgb(6500), rng)
        # The grey ratio is the luminance's, as the pipeline's.
        grey = (delta_rgb * lit) @ LUMINANCE_WEIGHTS / (lit @ LUMINANCE_WEIGHTS)
        solver = LightSolver(scene.bank, scene.render, config=UNBOUNDED)
        ratios = FrameRatios(grey, lit_rgb=lit, delta_rgb=delta_rgb)
        estimate = solver.step(ratios, frame=0, timestamp=0.0)
        rows, cols = _match(estimate, lights)
        assert len(rows) == 2
        for r, c in zip(rows, cols, strict=True):
            errors.append(abs(estimate.lights[r].cct_k - (warm, cool)[c]))
            # Shares of intensity x color, whatever the tint does to the luminance.
            assert estimate.lights[r].intensity == pytest.approx(intensities[c], abs=0.03)
        assert estimate.ambient_color == pytest.approx(cct_to_rgb(6500), abs=0.05)
    assert np.median(errors) <= 300


def test_tracking_sequence(scene, truth) -> None:
    """Static, a move, a switch off and on, a dimming: ids, jitter and response."""
    rng = np.random.default_rng(3)
    a, b = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)
    moved = truth.light_at(2.0, 55, 45)  # ~30 cm away
    timeline = []
    for frame in range(70):
        position_a = moved if frame >= 20 else a
        intensity_a = 0.2 if frame >= 55 else 0.4
        on_b = not 35 <= frame < 45
        lights = [position_a] + ([b] if on_b else [])
        intensities = [intensity_a] + ([0.25] if on_b else [])
        timeline.append((np.stack(lights), np.array(intensities)))

    solver = LightSolver(scene.bank, scene.render, config=UNBOUNDED)
    estimates = []
    for frame, (lights, intensities) in enumerate(timeline):
        delta = truth.ratio_map(scene.maps(lights), intensities, rng)
        estimates.append(solver.step(FrameRatios(delta), frame=frame, timestamp=frame / 30))

    def light_near(estimate, position):
        near = [x for x in estimate.lights if np.linalg.norm(x.position - position) < 0.15]
        return near[0] if near else None

    # Static: two lights every frame, same ids, sub-centimetre jitter.
    static = estimates[:20]
    assert all(len(e.lights) == 2 for e in static)
    id_a, id_b = light_near(static[0], a).id, light_near(static[0], b).id
    assert all({x.id for x in e.lights} == {id_a, id_b} for e in static)
    for position in (a, b):
        track = np.array([light_near(e, position).position for e in static[3:]])
        assert np.linalg.norm(track.std(axis=0)) <= 0.01
    # Static frames do not refine: the tracked maps are re-chosen.
    assert np.median([e.timing_ms["refine"] for e in static[1:]]) == 0.0

    # The move is followed within 3 frames, keeping the id.
    for e in estimates[23:35]:
        light = light_near(e, moved)
        assert light is not None and light.id == id_a
        assert np.linalg.norm(light.position - moved) < 0.05
    # Off within 3 frames, and back on with its old id.
    assert all(len(e.lights) == 1 for e in estimates[38:45])
    assert all(
        light_near(e, b) is not None and light_near(e, b).id == id_b for e in estimates[48:55]
    )
    # The dimming shows within 3 frames.
    for e in estimates[58:]:
        assert light_near(e, moved).intensity == pytest.approx(0.2, abs=0.05)


def test_a_move_shorter_than_the_grid_is_followed(scene, truth) -> None:
    # On real recordings the occluder mesh never reproduces a shadow exactly, and after a
    # short move no grid candidate beats the tracked map; here a track margin that no
    # candidate can win by stands for that. The probes around the light notice the move.
    rng = np.random.default_rng(4)
    light = truth.light_at(2.0, 60, 30)
    side = np.cross(light, [1.0, 0.0, 0.0])
    moved = light + 0.12 * side / np.linalg.norm(side)
    config = dataclasses.replace(UNBOUNDED, select=SelectConfig(threshold=0.3, track_margin=1.0))
    solver = LightSolver(scene.bank, scene.render, config=config)
    estimates = []
    for frame in range(22):
        position = light if frame < 8 else moved
        intensity = 0.4 if frame < 16 else 0.2
        delta = truth.ratio_map(scene.maps(position[None]), [intensity], rng)
        estimates.append(solver.step(FrameRatios(delta), frame=frame, timestamp=frame / 30))
    first = estimates[7].lights[0]
    assert np.linalg.norm(first.position - light) < 0.05
    for e in estimates[11:]:
        assert len(e.lights) == 1 and e.lights[0].id == first.id
        assert np.linalg.norm(e.lights[0].position - moved) < 0.05
    # Static frames before the move did not refit, nor did dimming after it.
    assert all(e.timing_ms["refine"] == 0.0 for e in estimates[1:8] + estimates[12:])


def test_another_light_switching_leaves_a_static_light_alone(scene, truth) -> None:
    # Its shadow overlaps the probes around the static light unequally, which changes their
    # coefficients unlike the light's own: read as a move, that was a refit every switch.
    rng = np.random.default_rng(5)
    a, b = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 60)
    solver = LightSolver(scene.bank, scene.render, config=UNBOUNDED)
    estimates = []
    for frame in range(24):
        on_b = not 8 <= frame < 16
        lights = np.stack([a, b] if on_b else [a])
        delta = truth.ratio_map(scene.maps(lights), [0.4, 0.3][: len(lights)], rng)
        estimates.append(solver.step(FrameRatios(delta), frame=frame, timestamp=frame / 30))
    id_a = next(x.id for x in estimates[0].lights if np.linalg.norm(x.position - a) < 0.1)
    positions = [x.position for e in estimates for x in e.lights if x.id == id_a]
    assert len(positions) == len(estimates)
    assert np.ptp(positions, axis=0).max() == 0.0
    assert all(e.timing_ms["refine"] == 0.0 for e in estimates[1:])


def _shaded_solver(scene, truth, rng: np.random.Generator, config: SolverConfig | None = None):
    """A solver fitting the falloff model, and a step of it on (2, 3) lights of shares 0.35
    and 0.3 (ratio map and 1 % noisy shading)."""
    falloff = truth.falloff(scene.points)
    solver = LightSolver(
        scene.bank,
        scene.render,
        falloff=falloff,
        centre=np.zeros(3),
        grid=scene.grid,
        config=UNBOUNDED if config is None else config,
    )

    def step(frame: int, lights: np.ndarray):
        intensities = np.array([0.35, 0.3])
        maps = scene.maps(lights)
        delta = truth.ratio_map(maps, intensities, rng)
        shading = 1 - intensities.sum() + intensities @ (falloff(lights) * maps)
        shading *= 1 + rng.normal(0.0, 0.01, shading.shape)
        ratios = FrameRatios(delta, shading=shading)
        return solver.step(ratios, frame=frame, timestamp=frame / 30)

    return solver, step


def _misplace(solver: LightSolver, scene, estimate, light: np.ndarray, position: np.ndarray) -> int:
    """Put the tracked light estimated nearest ``light`` at ``position``; its id."""
    light_id = min(estimate.lights, key=lambda x: np.linalg.norm(x.position - light)).id
    tracked = solver.state.light(light_id)
    solver.state = solver.state.with_lights(
        [
            dataclasses.replace(
                tracked,
                position=position,
                fitted=position,
                visibility=scene.render(position[None])[0].astype(np.float32),
            )
        ]
    )
    return light_id


def test_a_kept_light_is_refitted_when_another_changes(scene, truth) -> None:
    # A light found while another moves is fitted beside that light's passing column, and
    # its distance, which its shadow hardly fixes, can come out far off: measured 0.6 m on a
    # synthetic recording, kept for good because a tracked light is re-chosen through its
    # map. Here light b's track is put 30 % too far along its direction after the first
    # frame; when light a moves, b's fit is redone with a's new column.
    a, moved = truth.light_at(2.0, 60, 30), truth.light_at(2.0, 55, 45)
    b = truth.light_at(2.5, 50, 200)
    solver, step = _shaded_solver(scene, truth, np.random.default_rng(6))
    first = step(0, np.stack([a, b]))
    assert min(np.linalg.norm(x.position - b) for x in first.lights) < 0.05
    id_b = _misplace(solver, scene, first, b, 1.3 * b)
    for frame in range(1, 4):
        estimate = step(frame, np.stack([moved, b]))
        light_b = next(x for x in estimate.lights if x.id == id_b)
        assert np.linalg.norm(light_b.position - b) < 0.05


def test_a_faint_shadow_is_tracked_but_not_reported(scene, truth) -> None:
    rng = np.random.default_rng(5)
    lights = np.stack([truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)])
    delta = truth.ratio_map(
        scene.maps(lights), np.array([0.4, 0.012]), rng, noise=0.002, outliers=0.0
    )
    estimates, tracked = [], []
    for floor in (IntensityConfig().min_reported, 0.0):
        config = dataclasses.replace(UNBOUNDED, intensity=IntensityConfig(min_reported=floor))
        solver = LightSolver(scene.bank, scene.render, config=config)
        estimates.append(solver.step(FrameRatios(delta), frame=0, timestamp=0.0))
        tracked.append(len(solver.state.lights))
    shown, everything = estimates
    assert tracked == [2, 2]
    assert len(shown.lights) == 1 and shown.lights[0].intensity == pytest.approx(0.4, abs=0.01)
    faint = [light for light in everything.lights if light.intensity < 0.02]
    assert len(faint) == 1 and np.linalg.norm(faint[0].position - lights[1]) < 0.5


def test_a_faint_light_whose_own_shadow_is_lit_is_not_reported(scene, truth) -> None:
    # A light whose shadow lies mostly inside another's takes a small share of that one's
    # depth (a mesh that does not quite reproduce the real shadow), while where its shadow
    # is its own the table is lit: another light's shadow completed, not a light. A weak
    # light whose own shadow the frame shows is reported. The completing map is built by
    # hand: half of a's shadow, where the frame is deeper, and a patch of its own.
    a, weak = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)
    seen = scene.maps(np.stack([a, weak])).astype(np.float32)
    shadow_a = seen[0] < 0.5
    half = shadow_a & (np.cumsum(shadow_a) <= shadow_a.sum() // 2)
    patch = np.flatnonzero(~shadow_a & (seen[1] > 0.5))[:40]
    fringe = np.where(half, 0.0, 1.0).astype(np.float32)
    fringe[patch] = 0.0
    rng = np.random.default_rng(9)
    delta = 1.0 - 0.35 * shadow_a - 0.06 * (seen[1] < 0.5) - 0.05 * half
    delta = (delta + rng.normal(0.0, 0.002, delta.shape)).astype(np.float32)
    at = truth.light_at(2.2, 58, 34)
    lights = [TrackedLight(0, a, a, seen[0]), TrackedLight(1, weak, weak, seen[1])]
    lights.append(TrackedLight(2, at, at, fringe))
    shown = []
    for unseen_share in (IntensityConfig().unseen_share, 0.0):
        config = dataclasses.replace(
            UNBOUNDED, intensity=IntensityConfig(unseen_share=unseen_share)
        )
        solver = LightSolver(scene.bank, scene.render, config=config)
        estimate = solver.relight(FrameRatios(delta), lights, frame=0, timestamp=0.0)
        shown.append({x.id: x.intensity for x in estimate.lights})
    with_check, without = shown
    assert 0.02 <= without[2] < 0.1  # the completing light: reported without the check
    assert sorted(with_check) == [0, 1]
    assert with_check[1] == pytest.approx(0.06, abs=0.02)


def test_a_faint_light_whose_own_shadow_is_deeper_than_its_share_is_not_reported(
    scene, truth
) -> None:
    # A lamp's map falls short of its shadow (it moved since the map was rendered), and a
    # light the fit keeps covers that fringe and part of the lamp's map: it takes a small
    # share, while its own shadow, the fringe, is as deep as the lamp's. A light darkens
    # its own shadow by about its share, so that depth is the lamp's, not this light's. A
    # weak light whose own shadow is as deep as its share is still reported.
    a, weak = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)
    seen = scene.maps(np.stack([a, weak])).astype(np.float32)
    shadow_a = seen[0] < 0.5
    order = np.cumsum(shadow_a)
    fringe = shadow_a & (order > shadow_a.sum() - 400)
    rng = np.random.default_rng(9)
    delta = 1.0 - 0.12 * shadow_a - 0.06 * (seen[1] < 0.5)
    delta = (delta + rng.normal(0.0, 0.02, delta.shape)).astype(np.float32)
    short = np.where(shadow_a & ~fringe, 0.0, 1.0).astype(np.float32)
    over = np.where(fringe | (shadow_a & (order <= 1000)), 0.0, 1.0).astype(np.float32)
    at = truth.light_at(1.2, 70, 40)
    lights = [TrackedLight(0, a, a, short), TrackedLight(1, weak, weak, seen[1])]
    lights.append(TrackedLight(2, at, at, over))
    shown = []
    for deepest in (IntensityConfig().deepest_shadow, np.inf):
        config = dataclasses.replace(UNBOUNDED, intensity=IntensityConfig(deepest_shadow=deepest))
        solver = LightSolver(scene.bank, scene.render, config=config)
        estimate = solver.relight(FrameRatios(delta), lights, frame=0, timestamp=0.0)
        shown.append({x.id: x.intensity for x in estimate.lights})
    with_check, without = shown
    assert 0.02 <= without[2] < 0.06  # the light over the fringe: reported without the check
    assert sorted(with_check) == [0, 1]
    assert with_check[1] == pytest.approx(0.06, abs=0.01)


def test_drift_is_read_clear_of_the_other_lights_shadow_edges(scene, truth) -> None:
    # A real shadow overruns its map by a sample or two where the occluder mesh falls short;
    # next to a moving light's shadow that reads as a move of the static light's probes
    # (the default recording lost its static light so). Those pixels are left out.
    a, b = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)
    maps = scene.maps(np.stack([a, b])).astype(np.float32)
    state = SolverState(
        lights=tuple(
            TrackedLight(k, light, light, m)
            for k, (light, m) in enumerate(zip((a, b), maps, strict=True))
        )
    )
    # The probes keep the fitting frame's ratio where the others leave a light lit alone.
    delta, units = np.ones(maps.shape[1], np.float32), 2 * BudgetConfig().probe_cost
    shadow_a = maps[0] < 0.5
    for clearance in (0, 4):
        config = SolverConfig(drift=DriftConfig(clearance=clearance))
        solver = LightSolver(scene.bank, scene.render, grid=scene.grid, config=config)
        probed, _ = solver.probe(state, [0, 1], delta, units)
        lit = np.isfinite(probed.light(1).probes.delta)
        assert not lit[shadow_a].any()
        near_edge = ~shadow_a & scene.edge_band(shadow_a, clearance or 1)
        assert lit[near_edge].any() == (clearance == 0)
        assert lit[~shadow_a & ~scene.edge_band(shadow_a, 5)].all()
    probed, _ = LightSolver(scene.bank, scene.render).probe(state, [0], delta, units)
    assert np.isfinite(probed.light(0).probes.delta).all()


def _counting(render):
    """``render`` that also counts the maps it renders, in ``counting.maps``."""

    def counted(positions):
        maps = render(positions)
        counted.maps += len(maps)
        return maps

    counted.maps = 0
    return counted


def _bounded_solver(scene, truth, units: int, render=None):
    """A shaded solver with ``units`` of work a frame, its searches across directions."""
    config = SolverConfig(
        refine=dataclasses.replace(SolverConfig().refine, lateral=True, min_step=0.008),
        budget=BudgetConfig(units=units, select_rounds=1),
    )
    return LightSolver(
        scene.bank,
        render or scene.render,
        falloff=truth.falloff(scene.points),
        centre=np.zeros(3),
        grid=scene.grid,
        config=config,
    )


def _shaded_frame(scene, truth, rng, lights: np.ndarray, shares: np.ndarray) -> FrameRatios:
    maps = scene.maps(lights)
    delta = truth.ratio_map(maps, shares, rng)
    shading = 1 - shares.sum() + shares @ (truth.falloff(scene.points)(lights) * maps)
    return FrameRatios(delta, shading=shading * (1 + rng.normal(0.0, 0.01, shading.shape)))


def test_a_bounded_budget_bounds_every_frames_renders_and_settles(scene, truth) -> None:
    # A round of a search across a direction renders at most 10 maps (8 probes, the last
    # round's model maximiser, the light's own map scored anew on a later frame), and no unit
    # of work costs more than a round: a frame renders at most what its units and the
    # selection's rounds (one for each new light, three lights at most) pay for.
    units = 6
    bound = units * 10 + 3 * (10 + 2)
    with pytest.raises(ValueError, match="cannot pay"):
        BudgetConfig(units=4)
    rng = np.random.default_rng(9)
    light, share = truth.light_at(2.2, 55, 120), np.array([0.4])
    frames = [_shaded_frame(scene, truth, rng, light[None], share) for _ in range(14)]
    render = _counting(scene.render)
    solver = _bounded_solver(scene, truth, units, render)
    estimates, maps = [], []
    for frame, ratios in enumerate(frames):
        before = render.maps
        estimates.append(solver.step(ratios, frame=frame, timestamp=frame / 30))
        maps.append(render.maps - before)
    assert max(maps) <= bound, maps
    # Reported from the first frame on, under one id, and within 5 cm after ten frames.
    assert all(len(e.lights) == 1 for e in estimates)
    assert len({e.lights[0].id for e in estimates}) == 1
    errors = [np.linalg.norm(e.lights[0].position - light) for e in estimates]
    assert max(errors[10:]) < 0.05, errors
    # Run to its end, the same light's first frame renders far more (188 maps when written).
    render = _counting(scene.render)
    falloff = truth.falloff(scene.points)
    unbounded = LightSolver(
        scene.bank, render, falloff=falloff, centre=np.zeros(3), grid=scene.grid, config=UNBOUNDED
    )
    unbounded.step(frames[0], frame=0, timestamp=0.0)
    assert render.maps > 1.5 * bound


def test_a_far_light_moving_across_its_ray_keeps_the_distance_its_shading_gave(
    scene, truth
) -> None:
    # The shading hardly observes a far light's distance: on one frame's shading, noisier
    # than the frames the light stood still in, a fit of it alone moves it by a decimetre.
    # Moved across its ray by its shadows, what the earlier fits saw of its distance holds.
    rng = np.random.default_rng(12)
    share, x = np.array([0.5]), scene.points[:, 0]
    solver = _bounded_solver(scene, truth, 6)
    errors, off = [], []
    for frame in range(40):
        light = truth.light_at(2.8, 55, 120 + max(0, frame - 14) * 0.1)
        ratios = _shaded_frame(scene, truth, rng, light[None], share)
        if frame >= 14:
            noisy = ratios.shading * (1 + rng.normal(0.0, 0.15, x.shape))
            ratios = FrameRatios(ratios.delta, shading=noisy)
        estimate = solver.step(ratios, frame=frame, timestamp=frame / 30)
        if frame >= 14:
            (found,) = estimate.lights
            errors.append(float(np.linalg.norm(found.position - light)))
            off.append(abs(float(np.linalg.norm(found.position)) - 2.8))
    # Fitted anew each time it moved: 9.7 cm off in distance and 9.8 cm off in all (when
    # written); held, 1.6 cm and 2.6 cm.
    assert max(off) < 0.04, off
    assert max(errors) < 0.06, errors


def test_a_far_still_light_keeps_its_distance_when_another_comes_on(scene, truth) -> None:
    # The set of lights changes, not the still one: what the fits before observed of its
    # distance still holds, which one frame's shading, all the noisier here, hardly does.
    rng = np.random.default_rng(13)
    still, other = truth.light_at(2.8, 55, 120), truth.light_at(2.0, 60, 300)
    x = scene.points[:, 0]
    solver = _bounded_solver(scene, truth, 6)
    off = []
    for frame in range(30):
        lights, shares = still[None], np.array([0.5])
        if frame >= 14:
            lights, shares = np.stack([still, other]), np.array([0.4, 0.3])
        ratios = _shaded_frame(scene, truth, rng, lights, shares)
        if frame >= 14:
            noisy = ratios.shading * (1 + rng.normal(0.0, 0.15, x.shape))
            ratios = FrameRatios(ratios.delta, shading=noisy)
        estimate = solver.step(ratios, frame=frame, timestamp=frame / 30)
        if frame >= 14:
            found = min(estimate.lights, key=lambda y: np.linalg.norm(y.position - still))
            off.append(abs(float(np.linalg.norm(found.position)) - 2.8))
    # Its prior dropped when the other came on: 6 cm off in distance (when written); kept,
    # 1.3 cm.
    assert max(off) < 0.03, off


def test_a_bounded_run_is_the_same_run_twice(scene, truth) -> None:
    runs = []
    for _ in range(2):
        solver = _bounded_solver(scene, truth, 5)
        rng = np.random.default_rng(10)
        lights = np.stack([truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)])
        run = []
        for frame in range(8):
            ratios = _shaded_frame(scene, truth, rng, lights, np.array([0.35, 0.3]))
            estimate = solver.step(ratios, frame=frame, timestamp=frame / 30)
            run.append([(x.id, x.position.tolist(), x.intensity) for x in estimate.lights])
        runs.append(run)
    assert runs[0] == runs[1]


def test_a_light_that_jumps_keeps_its_id(scene, truth) -> None:
    # 0.8 m between two frames: past the gate of a light missed for a while, within that of
    # one chosen in the last frame.
    rng = np.random.default_rng(11)
    before, after = truth.light_at(2.0, 60, 30), truth.light_at(2.0, 55, 70)
    assert 0.5 < np.linalg.norm(after - before) < 1.5
    config = dataclasses.replace(UNBOUNDED, track=TrackConfig(moved_gate=1.5))
    solver = LightSolver(scene.bank, scene.render, config=config)
    ids = []
    for frame in range(6):
        light = before if frame < 3 else after
        delta = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
        estimate = solver.step(FrameRatios(delta), frame=frame, timestamp=frame / 30)
        assert len(estimate.lights) == 1
        ids.append(estimate.lights[0].id)
        assert np.linalg.norm(estimate.lights[0].position - light) < 0.1
    assert len(set(ids)) == 1
    # Within the gate alone, it is another light.
    solver = LightSolver(scene.bank, scene.render, config=UNBOUNDED)
    for frame in range(6):
        light = before if frame < 3 else after
        delta = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
        ids[frame] = solver.step(FrameRatios(delta), frame=frame, timestamp=0.0).lights[0].id
    assert len(set(ids)) == 2


def test_a_short_move_followed_by_aligning_the_shadows_edges(scene, truth) -> None:
    # As above, a track margin no candidate can win by stands for a mesh that never
    # reproduces a shadow exactly; the probes notice the move, then a step a frame of
    # shadow-edge alignment (three maps) brings the light there.
    rng = np.random.default_rng(4)
    light = truth.light_at(2.0, 60, 30)
    side = np.cross(light, [1.0, 0.0, 0.0])
    moved = light + 0.12 * side / np.linalg.norm(side)
    config = dataclasses.replace(
        UNBOUNDED,
        select=SelectConfig(threshold=0.3, track_margin=1.0),
        align=AlignConfig(enabled=True),
    )
    render = _counting(scene.render)
    solver = LightSolver(scene.bank, render, grid=scene.grid, config=config)
    estimates, maps = [], []
    for frame in range(24):
        position = light if frame < 8 else moved
        delta = truth.ratio_map(scene.maps(position[None]), [0.4], rng)
        before = render.maps
        estimates.append(solver.step(FrameRatios(delta), frame=frame, timestamp=frame / 30))
        maps.append(render.maps - before)
    first = estimates[7].lights[0]
    assert np.linalg.norm(first.position - light) < 0.05
    for e in estimates[16:]:
        assert len(e.lights) == 1 and e.lights[0].id == first.id
        assert np.linalg.norm(e.lights[0].position - moved) < 0.05
    # After the move, no frame renders more than a step and the probes made anew.
    assert max(maps[9:]) <= 3 + 6, maps
