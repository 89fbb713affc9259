"""Partial correlation given the other lights, and the local search of a light's position."""

from __future__ import annotations

import numpy as np

from lightest.solve.refine import PartialCorrelation, RefineConfig, refine_position

#: A search that pins the distance too (to 4 mm, in up to 24 rounds): the default leaves
#: it to the joint fit of the shading, which these tests do not run.
FINE = RefineConfig(min_step=0.004, max_rounds=24)


def test_partial_correlation_without_others_is_pearson() -> None:
    rng = np.random.default_rng(1)
    maps = (rng.random((4, 500)) > 0.2).astype(np.float32)
    delta = 0.5 + 0.5 * maps[0] + rng.normal(0, 0.05, 500)
    delta[::7] = np.nan
    mask = np.isfinite(delta)
    pearson = [np.corrcoef(m[mask], delta[mask])[0, 1] for m in maps]
    np.testing.assert_allclose(PartialCorrelation(delta)(maps), pearson, atol=1e-12)
    # Given map 0, map 0 itself is fully explained, and map 1 only by its own share.
    partial = PartialCorrelation(delta, [maps[0]])(maps[:2])
    assert partial[0] == 0.0 and abs(partial[1]) < 0.1


def test_partial_correlation_of_a_searchs_maps_matches_the_regression() -> None:
    """A search's uint8 maps differ on a few pixels: the products taken on those alone must
    give the coefficient of the residuals after regressing on the ambient and the others."""
    rng = np.random.default_rng(3)
    other = (rng.random(2000) > 0.3).astype(np.uint8)
    maps = np.repeat((rng.random(2000) > 0.2).astype(np.uint8)[None], 6, axis=0)
    for k in range(1, 6):
        flip = rng.choice(2000, 20 * k, replace=False)
        maps[k, flip] ^= 1
    delta = 0.3 + 0.4 * maps[2] + 0.2 * other + rng.normal(0, 0.05, 2000)
    delta[::9] = np.nan
    valid = np.isfinite(delta)
    basis = np.column_stack([np.ones(valid.sum()), other[valid]])

    def residual(y: np.ndarray) -> np.ndarray:
        return y - basis @ np.linalg.lstsq(basis, y, rcond=None)[0]

    expected = [
        np.corrcoef(residual(m[valid].astype(float)), residual(delta[valid]))[0, 1] for m in maps
    ]
    np.testing.assert_allclose(PartialCorrelation(delta, [other])(maps), expected, atol=1e-12)
    assert np.argmax(expected) == 2


def test_refinement_beats_the_grid(scene, truth) -> None:
    rng = np.random.default_rng(0)
    light = truth.light_at(2.5, 50, 200)
    delta = truth.ratio_map(scene.maps(light[None]), [0.3], rng)
    start = light + np.array([0.25, -0.2, 0.2])  # about one grid spacing off
    refined = refine_position(
        scene.render, PartialCorrelation(delta), start[None], step=0.2, config=FINE
    )
    assert np.linalg.norm(refined.position - light) < 0.05
    assert refined.correlation > PartialCorrelation(delta)(scene.maps(start[None]))[0]
    assert refined.renders <= 24


def test_a_search_that_runs_onto_a_discarded_place_is_abandoned(scene, truth) -> None:
    rng = np.random.default_rng(0)
    light = truth.light_at(2.5, 50, 200)
    delta = truth.ratio_map(scene.maps(light[None]), [0.3], rng)
    start = light + np.array([0.25, -0.2, 0.2])
    objective = PartialCorrelation(delta)
    full = refine_position(scene.render, objective, start[None], step=0.2)
    kept = refine_position(
        scene.render, objective, start[None], step=0.2, abandon=lambda position: False
    )
    np.testing.assert_array_equal(kept.position, full.position)
    # Everything within 0.2 m of the light is discarded: the search ends on its third move
    # there, well before it would have converged.
    moves: list[float] = []

    def near_light(position: np.ndarray) -> bool:
        moves.append(float(np.linalg.norm(position - light)))
        return moves[-1] < 0.2

    abandoned = refine_position(scene.render, objective, start[None], step=0.2, abandon=near_light)
    assert len(moves) >= 3 and all(d < 0.2 for d in moves[-3:])
    assert abandoned.renders < full.renders
    assert np.linalg.norm(abandoned.position - light) < 0.2
