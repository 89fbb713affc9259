"""Drift probes: maps a little off a fitted light that notice a move the grid does not."""

from __future__ import annotations

import numpy as np

from lightest.solve.drift import Drift, DriftConfig, make_probes, moved


def test_the_probes_of_a_light_gone_out_say_nothing(scene, truth) -> None:
    # Gone out, a light leaves only noise where its shadow was, and ratios of coefficients
    # near zero read as moves: seed 23 refitted a light that was off, and moved another.
    light = truth.light_at(2.0, 60, 30)
    rng = np.random.default_rng(8)
    visibility = scene.maps(light[None])
    delta = truth.ratio_map(visibility, [0.4], rng)
    probes = make_probes(light, visibility[0], delta, scene.render)
    frames = [truth.ratio_map(np.ones_like(visibility), [0.0], rng) for _ in range(8)]
    assert [moved(probes, frame) for frame in frames] == [Drift(None, None)] * 8
    anything = DriftConfig(min_correlation=-np.inf)
    assert any(moved(probes, frame, config=anything) != (None, None) for frame in frames)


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
    assert moved(probes, truth.ratio_map(visibility, [0.4], rng)) == (None, None)
    for k in (1, 4):
        there = scene.maps((light + probes.offsets[k])[None])
        assert moved(probes, truth.ratio_map(there, [0.4], rng)).toward == k


def test_a_gain_short_of_sure_is_a_move_when_it_repeats(scene, truth) -> None:
    # A soft shadow's penumbra makes a static light's gains wander by a few hundredths.
    light, probes, _, rng = _probed(scene, truth)
    unsure = DriftConfig(sure_margin=np.inf)
    there = truth.ratio_map(scene.maps((light + probes.offsets[1])[None]), [0.4], rng)
    assert moved(probes, there, config=unsure) == (None, 1)
    assert moved(probes, there, config=unsure, suspect=4) == (None, 1)
    assert moved(probes, there, config=unsure, suspect=1) == (1, None)
