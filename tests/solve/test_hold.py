"""Holding the lights of an unchanged scene: what counts as a change, and that holding gives
the lights a full selection would."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lightest.interfaces import FrameRatios
from lightest.solve import LightSolver, SelectConfig, SolverConfig, sample_blocks
from lightest.solve.hold import HoldConfig, unchanged
from lightest.solve.refine import RefineConfig

UNBOUNDED = SolverConfig(
    select=SelectConfig(threshold=0.3), refine=RefineConfig(min_step=0.004, max_rounds=24)
)


@pytest.fixture(scope="module")
def blocks(scene) -> np.ndarray:
    """4 x 4 blocks of the conftest's plane grid (its samples in raster order)."""
    xs, ys = np.unique(scene.points[:, 0]), np.unique(scene.points[:, 1])
    grid = np.zeros((len(ys), len(xs)), dtype=bool)
    grid[np.searchsorted(ys, scene.points[:, 1]), np.searchsorted(xs, scene.points[:, 0])] = True
    return sample_blocks(grid)


def test_noise_and_outliers_are_no_change_but_a_weak_new_shadow_is(scene, truth, blocks):
    rng = np.random.default_rng(0)
    light, weak = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 45, 200)
    anchor = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
    # Fresh noise and 2 % fresh outliers on every sample: no block mean moves.
    again = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
    assert unchanged(again, anchor, blocks)
    # Compared sample by sample, the outliers alone are a change.
    assert not unchanged(again, anchor)
    # A light of a tenth of the irradiance switched on.
    both = truth.ratio_map(scene.maps(np.stack([light, weak])), [0.4, 0.1], rng)
    assert not unchanged(both, anchor, blocks)
    assert not unchanged(again, anchor, blocks, HoldConfig(enabled=False))


def test_held_frames_give_the_lights_of_a_full_selection(scene, truth, blocks):
    a, b = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)
    solvers = [
        LightSolver(scene.bank, scene.render, blocks=blocks, config=UNBOUNDED),
        LightSolver(
            scene.bank,
            scene.render,
            config=dataclasses.replace(UNBOUNDED, hold=HoldConfig(enabled=False)),
        ),
    ]
    runs: list[list] = [[], []]
    for frame in range(14):
        lights = np.stack([a, b] if frame >= 8 else [a])
        shares = [0.4, 0.3][: len(lights)]
        delta = truth.ratio_map(scene.maps(lights), shares, np.random.default_rng(frame))
        for solver, run in zip(solvers, runs, strict=True):
            run.append(solver.step(FrameRatios(delta), frame=frame, timestamp=frame / 30))
    held, selected = runs
    assert [e.held for e in held] == [False] + [True] * 7 + [False] + [True] * 5
    assert not any(e.held for e in selected)
    for h, s in zip(held, selected, strict=True):
        assert [x.id for x in h.lights] == [x.id for x in s.lights]
        for x, y in zip(h.lights, s.lights, strict=True):
            assert np.array_equal(x.position, y.position)
            assert x.intensity == pytest.approx(y.intensity, abs=1e-9)
            assert x.correlation == pytest.approx(y.correlation, abs=1e-4)  # float32 sums
    assert len(held[8].lights) == 2


def test_a_dimming_light_is_held_and_one_going_out_is_not(scene, truth, blocks):
    a, b = truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)
    maps = scene.maps(np.stack([a, b]))
    solver = LightSolver(scene.bank, scene.render, blocks=blocks, config=UNBOUNDED)
    dims = [0.3, 0.3, 0.25, 0.2, 0.15, 0.1, 0.15]
    estimates = []
    for frame, share in enumerate(dims):
        delta = truth.ratio_map(maps, [0.4, share], np.random.default_rng(frame))
        estimates.append(solver.step(FrameRatios(delta), frame=frame, timestamp=frame / 30))
    # Only the dimming shadow changed: no new selection, the intensities follow.
    assert [e.held for e in estimates] == [False] + [True] * (len(dims) - 1)
    for estimate, share in zip(estimates, dims, strict=True):
        assert [x.id for x in estimate.lights] == [x.id for x in estimates[0].lights]
        by_distance = sorted(estimate.lights, key=lambda x: np.linalg.norm(x.position - b))
        assert by_distance[0].intensity == pytest.approx(share, abs=0.03)
    # Gone out: its shadow no longer correlates, so the lights are selected anew.
    delta = truth.ratio_map(maps[:1], [0.4], np.random.default_rng(len(dims)))
    out = solver.step(FrameRatios(delta), frame=len(dims), timestamp=len(dims) / 30)
    assert not out.held
    assert len(out.lights) == 1
    assert np.linalg.norm(out.lights[0].position - a) < 0.3
