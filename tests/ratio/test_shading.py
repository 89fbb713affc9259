"""A frame's ratios and shading on the working samples, against an analytic shadow."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.pooling import block_pooling
from lightest.ratio import RatioEstimator
from lightest.ratio.shading import ShadingConfig, ShadingSampler


def _sampler(make_shadow_scene, **config) -> tuple:
    scene = make_shadow_scene()
    rng = np.random.default_rng(5)
    estimator = RatioEstimator(scene.geometry, scene.reference(rng=rng))
    pooling = block_pooling(estimator.work_plane, 1)
    step = scene.shadow.shape[0] // estimator.work_plane.shape[0]
    shadow = scene.shadow[::step, ::step][estimator.work_plane]
    # The centre: the lit sample nearest the middle of the plane's samples.
    rows, cols = np.nonzero(estimator.work_plane)
    middle = np.hypot(rows - rows.mean(), cols - cols.mean()) + 1e9 * shadow
    sampler = ShadingSampler(estimator, pooling, int(np.argmin(middle)), ShadingConfig(**config))
    return scene, rng, sampler, shadow


@pytest.mark.parametrize("gain", [0.6, 1.0, 1.5])
def test_soft_ratio_and_shading_hold_at_any_exposure(make_shadow_scene, gain: float) -> None:
    scene, rng, sampler, shadow = _sampler(make_shadow_scene)
    ratios = sampler(scene.frame(gain, rng=rng))
    known = np.isfinite(ratios.delta)
    assert known.mean() > 0.95
    # Lit samples are at the lit level; the umbra at the ambient share of it.
    assert np.median(ratios.delta[known & ~shadow]) == pytest.approx(1.0, abs=0.02)
    assert np.median(ratios.delta[known & shadow]) == pytest.approx(scene.ambient, abs=0.03)
    # Shading is 1 where fully lit at the centre, whatever the exposure; white light.
    assert ratios.shading is not None and ratios.shading_rgb is not None
    assert np.nanmedian(ratios.shading[~shadow]) == pytest.approx(1.0, abs=0.02)
    np.testing.assert_allclose(ratios.lit_rgb, 1.0, atol=0.03)
    np.testing.assert_allclose(np.nanmedian(ratios.shading_rgb[~shadow], axis=0), 1.0, atol=0.03)


def test_hard_ratio_is_the_votes_own(make_shadow_scene) -> None:
    scene, rng, sampler, _ = _sampler(make_shadow_scene, soft=False)
    color = scene.frame(1.0, rng=rng)
    votes = sampler.ratio.ratios(sampler.ratio.sample_linear(color))
    np.testing.assert_array_equal(sampler(color).delta, votes)


def test_a_frame_with_nothing_lit_has_only_the_votes(make_shadow_scene) -> None:
    scene, rng, sampler, _ = _sampler(make_shadow_scene)
    dark = (scene.frame(1.0, rng=rng) * 0.0).astype(np.uint8)
    ratios = sampler(dark)
    assert ratios.shading is None and ratios.shading_rgb is None
