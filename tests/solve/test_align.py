"""Shadow-edge alignment on exact shadows: it converges, and it leaves an aligned light be."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.solve.align import AlignConfig, align_step, lateral_axes


def _lateral_error(position: np.ndarray, light: np.ndarray) -> float:
    """Distance (m) of ``position`` from the ray through ``light`` from the origin."""
    ray = light / np.linalg.norm(light)
    off = position - light
    return float(np.linalg.norm(off - (off @ ray) * ray))


@pytest.mark.parametrize("offset", [0.03, 0.1])
def test_steps_bring_the_shadow_edge_onto_the_frames(scene, truth, offset: float) -> None:
    rng = np.random.default_rng(0)
    light = truth.light_at(2.0, 60, 30)
    delta = truth.ratio_map(scene.maps(light[None]), [0.4], rng)
    axes = lateral_axes(light, np.zeros(3))
    position = light + offset * (axes[0] + 0.5 * axes[1])
    errors = [_lateral_error(position, light)]
    for _ in range(5):
        step = align_step(
            position,
            delta,
            scene.render,
            scene.grid,
            regions=np.where(scene.grid.interior(2), 0, -1),
            centre=np.zeros(3),
        )
        assert step.edge > 200
        position = step.position
        errors.append(_lateral_error(position, light))
    # A plane sample is 7 mm; 1 cm of lateral error moves the edge by about 2 mm there, so
    # 2 cm is about half a sample of edge: what a few hundred quantised edge samples pin.
    assert errors[-1] < 0.02 < errors[0] and errors[-1] < errors[0] / 2


def test_an_aligned_light_hardly_moves(scene, truth) -> None:
    rng = np.random.default_rng(1)
    light = truth.light_at(2.5, 50, 200)
    delta = truth.ratio_map(scene.maps(light[None]), [0.35], rng)
    step = align_step(light, delta, scene.render, scene.grid, centre=np.zeros(3))
    assert step.step < 0.01
    np.testing.assert_array_equal(step.visibility, scene.maps(light[None])[0])


def test_a_light_without_an_edge_in_view_stays(scene, truth) -> None:
    rng = np.random.default_rng(2)
    light = truth.light_at(2.0, 60, 30)
    lit = truth.ratio_map(np.ones((1, len(scene.points))), [0.0], rng)
    step = align_step(light, lit, scene.render, scene.grid, config=AlignConfig())
    assert step.step == 0.0 and step.edge < AlignConfig().min_edge
    np.testing.assert_array_equal(step.position, light)
