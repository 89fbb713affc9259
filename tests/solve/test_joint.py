"""The joint position fit on exact shadows: it must undo the distance errors shadows hide."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lightest.solve import JointConfig
from lightest.solve.joint import Prior, fit_positions

SHARES = np.array([0.35, 0.3])


@pytest.fixture(scope="module")
def lights(truth) -> np.ndarray:
    return np.stack([truth.light_at(2.0, 60, 30), truth.light_at(2.5, 50, 200)])


@pytest.fixture(scope="module")
def shading(scene, truth, lights) -> np.ndarray:
    """1 % noisy shading of ``lights`` at an arbitrary exposure, 2 % of it wild."""
    rng = np.random.default_rng(0)
    maps = scene.maps(lights)
    shading = 1 - SHARES.sum() + SHARES @ (truth.falloff(scene.points)(lights) * maps)
    shading *= 0.7 * (1 + rng.normal(0.0, 0.01, shading.shape))
    wild = rng.random(shading.shape) < 0.02
    shading[wild] = rng.uniform(0.0, 1.0, int(wild.sum()))
    return shading


def _misplaced(lights: np.ndarray) -> np.ndarray:
    """The lights 25 % too far and 20 % too near along their directions, turned 1 degree
    about the plane normal: what the shadows alone leave."""
    turn = np.radians(1.0)
    rotation = np.array(
        [[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0, 0, 1]]
    )
    return (np.array([[1.25], [0.8]]) * lights) @ rotation.T


def _errors(positions: np.ndarray, lights: np.ndarray) -> np.ndarray:
    return np.linalg.norm(positions - lights, axis=1)


def test_lights_far_off_along_their_directions_come_back(scene, truth, lights, shading) -> None:
    start = _misplaced(lights)
    assert _errors(start, lights).min() > 0.5
    fitted = fit_positions(
        truth.falloff(scene.points), start, scene.maps(lights), shading, [1, 1]
    ).positions
    assert _errors(fitted, lights).max() < 0.05  # measured 2.5 cm, the noise's limit here


def test_a_light_fitted_beside_anothers_error_takes_it_up(scene, truth, lights, shading) -> None:
    # Why the positions are fitted together: started at its true place beside the other
    # light's wrong one, a light alone is pushed off to explain the other's error.
    start = _misplaced(lights)
    start[0] = lights[0]
    falloff, maps = truth.falloff(scene.points), scene.maps(lights)
    alone = fit_positions(falloff, start, maps, shading, [True, False]).positions
    assert np.array_equal(alone[1], start[1])
    assert _errors(alone, lights)[0] > 0.08  # measured 12.1 cm
    together = fit_positions(falloff, start, maps, shading, [True, True]).positions
    assert _errors(together, lights).max() < 0.05


def test_nothing_moves_without_free_lights_or_pixels(scene, truth, lights, shading) -> None:
    start = _misplaced(lights)
    falloff, maps = truth.falloff(scene.points), scene.maps(lights)
    assert np.array_equal(fit_positions(falloff, start, maps, shading, [False, False])[0], start)
    few = np.full_like(shading, np.nan)
    few[:60] = shading[:60]
    assert np.array_equal(fit_positions(falloff, start, maps, few, [True, True])[0], start)


def test_the_prior_holds_directions_and_leaves_distances_free(
    scene, truth, lights, shading
) -> None:
    # Shadows pin the directions; a tight prior keeps the fit on their rays from the centre.
    start = np.array([[1.25], [0.8]]) * lights
    config = JointConfig(direction_sigma_deg=0.01)
    falloff, maps = truth.falloff(scene.points), scene.maps(lights)
    fitted = fit_positions(falloff, start, maps, shading, [True, True], config=config)[0]
    unit = start / np.linalg.norm(start, axis=1, keepdims=True)
    lateral = fitted - np.sum(fitted * unit, axis=1, keepdims=True) * unit
    assert np.linalg.norm(lateral, axis=1).max() < 0.002
    assert np.abs(np.linalg.norm(fitted, axis=1) - np.linalg.norm(lights, axis=1)).max() < 0.05


def test_a_prior_weighs_earlier_fits_by_what_they_observed(scene, truth, lights) -> None:
    # Fitted once where the lights are, then on shading of light 0 moved 10-40 cm away
    # from the camera along its direction: fitted again from the first fit's information
    # alone as its prior, it goes part of the way. Less than half, as the shading observes
    # a farther light's distance less well than the nearer one's the prior recorded.
    falloff = truth.falloff(scene.points)
    rng = np.random.default_rng(1)

    def shading(positions: np.ndarray) -> np.ndarray:
        clean = 1 - SHARES.sum() + SHARES @ (falloff(positions) * scene.maps(positions))
        return 0.7 * clean * (1 + rng.normal(0.0, 0.01, clean.shape))

    first = fit_positions(falloff, lights, scene.maps(lights), shading(lights), [True, True])
    information = first.information[0]
    assert np.allclose(information, information.T)
    assert np.linalg.eigvalsh(information).min() > 0
    for move in (0.1, 0.2, 0.4):
        moved = lights.copy()
        moved[0] *= 1 + move / np.linalg.norm(lights[0])
        now, maps = shading(moved), scene.maps(moved)
        free = fit_positions(falloff, first.positions, maps, now, [True, True]).positions
        priors = [Prior(first.positions[0], information), None]
        held = fit_positions(falloff, first.positions, maps, now, [True, True], priors=priors)
        start, freed, kept = (np.linalg.norm(p[0]) for p in (first.positions, free, held[0]))
        assert abs(freed - np.linalg.norm(moved[0])) < 0.03  # unheld, it follows the shading
        assert 0.1 < (kept - start) / (freed - start) < 0.5


def test_no_light_is_fitted_into_the_scene(scene, truth) -> None:
    # Shading that a light 0.2 m from the centre would explain best: started at 0.6 m on
    # the same ray, the fit goes there when nothing stops it, and stops short of the
    # scene when the configured minimum distance does.
    falloff = truth.falloff(scene.points)
    inside, start = truth.light_at(0.2, 60, 30), truth.light_at(0.6, 60, 30)
    maps = scene.maps(start[None])
    shading = 0.4 + 0.6 * falloff(inside[None])[0] * maps[0]
    free = JointConfig(min_distance=0.0, direction_sigma_deg=None)
    unbounded = fit_positions(falloff, start[None], maps, shading, [True], config=free)
    assert np.linalg.norm(unbounded.positions[0]) < 0.3
    bounded = dataclasses.replace(free, min_distance=0.3)
    fitted = fit_positions(falloff, start[None], maps, shading, [True], config=bounded)
    assert np.linalg.norm(fitted.positions[0]) >= 0.3
