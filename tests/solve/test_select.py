"""The greedy selection of lights on the candidate grid, tracked maps first."""

from __future__ import annotations

import numpy as np

from lightest.solve import SelectConfig
from lightest.solve.correlate import Matching
from lightest.solve.select import select_lights, too_near


def test_each_light_found_at_its_nearest_candidate(scene, truth) -> None:
    rng = np.random.default_rng(2)
    lights = np.stack([truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)])
    # Put the lights exactly on candidates: the selection must return those candidates.
    on_grid = [int(np.argmin(np.linalg.norm(scene.bank.positions - p, axis=1))) for p in lights]
    maps = scene.maps(scene.bank.positions[on_grid])
    delta = truth.ratio_map(maps, [0.4, 0.25], rng)
    picks = select_lights(scene.bank, delta)
    assert [p.candidate for p in picks] == on_grid
    assert picks[0].correlation > picks[1].correlation > 0.5
    # Sub-grid positions stay within one grid spacing of the candidate.
    for pick, index in zip(picks, on_grid, strict=True):
        assert np.linalg.norm(pick.position - scene.bank.positions[index]) < scene.bank.spacing


def test_zero_lights_is_a_valid_answer(scene, truth) -> None:
    rng = np.random.default_rng(3)
    n = scene.bank.n_pixels
    # Fully lit (noise and outliers only), nothing known, constant.
    lit = truth.ratio_map(np.ones((1, n)), [0.0], rng)
    assert select_lights(scene.bank, lit) == []
    assert select_lights(scene.bank, np.full(n, np.nan, np.float32)) == []
    assert select_lights(scene.bank, np.ones(n, np.float32)) == []


def test_max_lights_and_threshold(scene, truth) -> None:
    rng = np.random.default_rng(4)
    lights = np.stack(
        [truth.light_at(d, e, a) for d, e, a in [(2, 60, 30), (2.4, 50, 150), (1.8, 45, 270)]]
    )
    delta = truth.ratio_map(scene.maps(lights), [0.3, 0.25, 0.2], rng)
    assert len(select_lights(scene.bank, delta)) == 3
    assert len(select_lights(scene.bank, delta, config=SelectConfig(max_lights=2))) == 2
    assert select_lights(scene.bank, delta, config=SelectConfig(threshold=0.99)) == []


def test_tracked_map_wins_within_margin_and_is_kept_by_hysteresis(scene, truth) -> None:
    rng = np.random.default_rng(5)
    light = truth.light_at(2.2, 55, 80)
    visibility = scene.maps(light[None])
    delta = truth.ratio_map(visibility, [0.4], rng)
    hard = SelectConfig(threshold=0.3)
    picks = select_lights(scene.bank, delta, pool=light[None], pool_maps=visibility, config=hard)
    assert len(picks) == 1 and picks[0].track == 0
    # A faint shadow (low correlation): too weak for a new light, kept for a tracked one.
    faint = truth.ratio_map(visibility, [0.05], rng)
    config = SelectConfig(threshold=0.3, keep_threshold=0.1)
    picks = select_lights(scene.bank, faint, config=config)
    correlation = Matching(scene.bank, faint).correlate(visibility)[0][0]
    assert 0.1 < correlation < 0.3
    assert picks == []
    picks = select_lights(scene.bank, faint, pool=light[None], pool_maps=visibility, config=config)
    assert [p.track for p in picks] == [0]


def test_a_second_light_beside_the_first_is_passed_over(scene, truth) -> None:
    # Two lights on neighbouring candidates cast nearly one shadow plus a fringe, which is
    # what a single light over a slightly oversized occluder leaves: within min_separation
    # of the first, the second is passed over.
    rng = np.random.default_rng(6)
    first = int(np.argmin(np.linalg.norm(scene.bank.positions - truth.light_at(2.0, 60, 30), 1)))
    second = int(scene.bank.neighbours[first, 1])
    lights = scene.bank.positions[[first, second]]
    apart = float(np.linalg.norm(lights[0] - lights[1]))
    delta = truth.ratio_map(scene.maps(lights), [0.4, 0.3], rng)
    loose = SelectConfig(min_separation=0.0)
    found = {p.candidate for p in select_lights(scene.bank, delta, config=loose)}
    assert {first, second} <= found
    strict = SelectConfig(min_separation=1.5 * apart)
    picks = select_lights(scene.bank, delta, config=strict)
    chosen = [p.candidate for p in picks]
    assert chosen[0] in (first, second) and not {first, second} <= set(chosen)


def test_lights_along_one_direction_from_the_centre_are_too_near() -> None:
    # Shadows pin a light's direction, not its distance: 0.6 m farther along the same ray
    # is the same light, 0.6 m across it is another one.
    centre = np.array([0.0, 0.0, 1.0])
    light = centre + np.array([0.0, -1.5, -1.0])
    ray = (light - centre) / np.linalg.norm(light - centre)
    across = np.cross(ray, [1.0, 0.0, 0.0])
    others = np.stack([light + 0.6 * ray, light + 0.6 * across, light + 0.1 * across])
    config = SelectConfig(min_separation=0.4, min_angle=10.0)
    np.testing.assert_array_equal(too_near(others, light, config, centre), [True, False, True])
    # Without a centre only the distance counts.
    np.testing.assert_array_equal(too_near(others, light, config), [False, False, True])


def test_a_known_fringe_is_passed_over_without_refining_it(scene, truth) -> None:
    rng = np.random.default_rng(6)
    first = int(np.argmin(np.linalg.norm(scene.bank.positions - truth.light_at(2.0, 60, 30), 1)))
    second = int(scene.bank.neighbours[first, 1])
    lights = scene.bank.positions[[first, second]]
    delta = truth.ratio_map(scene.maps(lights), [0.4, 0.3], rng)
    refined: list[int] = []

    def refine(position, candidate, others, passed_over):
        # Every candidate refines onto the first light: the second is its fringe.
        refined.append(candidate)
        return scene.bank.positions[first], scene.bank.visibility(first)

    config = SelectConfig(min_separation=0.1)
    fringe: set[int] = set()
    picks = select_lights(scene.bank, delta, config=config, refine=refine, fringe=fringe)
    assert [p.candidate for p in picks] == [refined[0]] and refined[1] in fringe
    refined.clear()
    known = set(fringe)
    again = select_lights(scene.bank, delta, config=config, refine=refine, fringe=fringe)
    assert [p.candidate for p in again] == [p.candidate for p in picks]
    # Only the light itself is refined again, none of the fringe already passed over.
    assert refined[0] == picks[0].candidate and not set(refined) & known


def test_a_tracked_light_whose_shadow_a_new_one_covers_is_kept(scene, truth) -> None:
    # A low light's long shadow covers nearly all of a high light's: once it is dropped,
    # too few of the tracked light's pixels are left to judge it by, and it keeps the
    # coefficient it has on the whole map.
    rng = np.random.default_rng(9)
    low, high = truth.light_at(1.4, 35, 80), truth.light_at(2.5, 60, 80)
    maps = scene.maps(np.stack([low, high]))
    shadow_low, shadow_high = maps == 0
    least = SelectConfig().min_shadow_fraction
    assert (shadow_high & ~shadow_low).mean() < least <= shadow_high.mean()
    delta = truth.ratio_map(maps, [0.4, 0.3], rng)
    centre = np.zeros(3)
    hard = SelectConfig(threshold=0.3)  # at the default 0.17 what is left makes a third pick
    alone = select_lights(scene.bank, delta, centre=centre, config=hard)
    assert [p.track for p in alone] == [None]
    new = alone[0]
    # A track of the new light itself, where it was (along its ray, beyond merging), whose
    # shadow the new one covers too: that is the same light, not kept beside it.
    stale_shadow = (new.visibility < 0.5) & (np.arange(len(delta)) % 2 == 0)
    stale = new.position * (1.0 + 0.6 / np.linalg.norm(new.position))
    pool = np.stack([stale, high])
    pool_maps = np.stack([1.0 - stale_shadow, maps[1]]).astype(np.float32)
    picks = select_lights(
        scene.bank, delta, pool=pool, pool_maps=pool_maps, centre=centre, config=hard
    )
    assert [p.track for p in picks] == [None, 1]
    assert np.array_equal(picks[1].position, high)
    # A track not chosen in the last frame is not kept so: most are where a moving light was.
    unseen = np.array([True, False])
    picks = select_lights(
        scene.bank,
        delta,
        pool=pool,
        pool_maps=pool_maps,
        centre=centre,
        pool_seen=unseen,
        config=hard,
    )
    assert [p.track for p in picks] == [None]


def test_a_lower_threshold_finds_a_light_whose_shadow_others_mostly_cover(scene, truth) -> None:
    bank = scene.bank
    shadows = bank.by_light.toarray()
    first = int(np.argmin(np.linalg.norm(bank.positions - truth.light_at(2.0, 60, 30), axis=1)))
    second = int(np.argmin(np.linalg.norm(bank.positions - truth.light_at(2.4, 50, 200), axis=1)))
    covered = (shadows * (shadows[first] + shadows[second] > 0)).sum(axis=1)
    size = shadows.sum(axis=1)
    # A third light whose shadow of 900 samples or more lies the most, up to 85 %, inside
    # the first two's.
    inside = covered / np.maximum(size, 1)
    third = int(np.argmax(np.where((size >= 900) & (inside <= 0.85), inside, 0)))
    lights = bank.positions[[first, second, third]]
    delta = truth.ratio_map(scene.maps(lights), [0.35, 0.3, 0.2], np.random.default_rng(5))
    # 0.3, the threshold for the votes' hard ratio, finds two; the default, for the soft
    # ratio that keeps weak shadows, the third.
    assert len(select_lights(bank, delta, config=SelectConfig(threshold=0.3))) == 2
    picks = select_lights(bank, delta)
    assert len(picks) == 3 and 0.17 <= picks[2].correlation < 0.3
    assert np.linalg.norm(picks[2].position - lights[2]) < bank.spacing
