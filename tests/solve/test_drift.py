"""Drift probes: maps a little off a fitted light that notice a move the grid does not."""

from __future__ import annotations

import numpy as np

from lightest.solve.drift import DriftConfig, Probes, make_probes, moved


def _read(probes: Probes, frame, **kwargs) -> tuple[int | None, int | None]:
    """What ``moved`` reads of one frame: the probe moved toward, and the suspect."""
    drift = moved(probes, frame, **kwargs)
    return drift.toward, drift.suspect


def test_the_probes_of_a_light_gone_out_say_nothing(scene, truth) -> None:
    # Gone out, a light leaves only noise where its shadow was, and ratios of coefficients
    # near zero read as moves: seed 23 refitted a light that was off, and moved another.
    light = truth.light_at(2.0, 60, 30)
    rng = np.random.default_rng(8)
    visibility = scene.maps(light[None])
    delta = truth.ratio_map(visibility, [0.4], rng)
    probes = make_probes(light, visibility[0], delta, scene.render)
    frames = [truth.ratio_map(np.ones_like(visibility), [0.0], rng) for _ in range(8)]
    assert [_read(probes, frame) for frame in frames] == [(None, None)] * 8
    anything = DriftConfig(min_correlation=-np.inf)
    assert any(_read(probes, frame, config=anything) != (None, None) for frame in frames)


def _probed(scene, truth):
    """A light 2 m off with its probes, its map and the noise generator that drew its frame."""
    light = truth.light_at(2.0, 60, 30)
    rng = np.random.default_rng(9)
    visibility = scene.maps(light[None])
    delta = truth.ratio_map(visibility, [0.4], rng)
    probes = make_probes(light, visibility[0], delta, scene.render, centre=np.zeros(3))
    return light, probes, visibility, rng


def test_a_light_moved_by_a_probes_offset_is_read_as_that_probe(scene, truth) -> None:
    light, probes, visibility, rng = _probed(scene, truth)
    assert probes.offsets.shape == (6, 3)
    assert _read(probes, truth.ratio_map(visibility, [0.4], rng)) == (None, None)
    for k in (1, 4):
        there = scene.maps((light + probes.offsets[k])[None])
        assert moved(probes, truth.ratio_map(there, [0.4], rng)).toward == k


def test_a_gain_short_of_sure_is_a_move_when_it_repeats(scene, truth) -> None:
    # A soft shadow's penumbra makes a static light's gains wander by a few hundredths.
    light, probes, _, rng = _probed(scene, truth)
    unsure = DriftConfig(sure_margin=np.inf)
    there = truth.ratio_map(scene.maps((light + probes.offsets[1])[None]), [0.4], rng)
    assert _read(probes, there, config=unsure) == (None, 1)
    assert _read(probes, there, config=unsure, suspect=4) == (None, 1)
    assert _read(probes, there, config=unsure, suspect=1) == (1, None)


def _soft(scene, light, rng: np.random.Generator, radius: float = 0.02) -> np.ndarray:
    """(1, N) map of a lamp of about ``radius`` m drawn from eight points of it: each
    frame's penumbra is another, as a real one's is reshaped by noise and compression."""
    return scene.maps(light + rng.normal(0.0, radius, (8, 3))).mean(axis=0, keepdims=True)


def _still_moves(scene, truth, config: DriftConfig, seed: int, frames: int = 12) -> int:
    """Moves read in ``frames`` frames of a still soft lamp after the frame it was fitted on."""
    light = truth.light_at(2.0, 60, 30)
    rng = np.random.default_rng(seed)
    fitted = truth.ratio_map(_soft(scene, light, rng), [0.4], rng)
    visibility = scene.maps(light[None])[0]
    probes = make_probes(light, visibility, fitted, scene.render, centre=np.zeros(3))
    suspect, moves = None, 0
    for _ in range(frames):
        frame = truth.ratio_map(_soft(scene, light, rng), [0.4], rng)
        drift = moved(probes, frame, config=config, suspect=suspect)
        probes, suspect = drift.probes, drift.suspect
        moves += drift.toward is not None
    return moves


def test_a_still_soft_lamps_wandering_penumbra_is_not_a_move(scene, truth) -> None:
    # The fitting frame's wander stays in every later frame's gains, the same way each
    # time: against it alone, two frames running pass the margin toward the same probe.
    seeds = range(8)
    against_the_fit = DriftConfig(baseline_frames=1)
    assert sum(_still_moves(scene, truth, against_the_fit, seed) for seed in seeds) >= 6
    assert sum(_still_moves(scene, truth, DriftConfig(), seed) for seed in seeds) <= 2


def test_a_move_after_the_baseline_is_read_as_its_probe(scene, truth) -> None:
    light, probes, visibility, rng = _probed(scene, truth)
    for _ in range(DriftConfig().baseline_frames + 2):
        drift = moved(probes, truth.ratio_map(visibility, [0.4], rng))
        assert drift.toward is None
        probes = drift.probes
    assert probes.readings == DriftConfig().baseline_frames
    there = scene.maps((light + probes.offsets[2])[None])
    assert moved(probes, truth.ratio_map(there, [0.4], rng)).toward == 2
