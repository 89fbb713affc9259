"""The ratio maps ``lightest ratio`` writes, against an analytic partial shadow."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.ratio import MAP_VARIANTS, RatioEstimator, SoftRatioMaps, ratio_maps

#: Irradiance left in the shadow when a light of share 0.2 is blocked and the other light
#: and the ambient (0.8 together) still shine.
PARTIAL = 0.8


@pytest.fixture
def partial(make_shadow_scene):
    """A scene whose shadow is that of the weaker of two lights, one frame of it, and its
    reference."""
    scene = make_shadow_scene(ambient=PARTIAL)
    rng = np.random.default_rng(7)
    return scene, scene.frame(1.3, rng=rng), scene.reference(rng=rng)


def test_soft_map_keeps_a_partial_shadow_the_votes_call_lit(partial) -> None:
    scene, color, reference = partial
    soft = ratio_maps(scene.geometry, reference)(color).delta
    paper = ratio_maps(scene.geometry, reference, "paper")(color).delta
    plane = scene.geometry.plane.inliers
    shadow, lit = scene.shadow & np.isfinite(soft), plane & ~scene.shadow & np.isfinite(soft)
    assert (np.isfinite(soft) & plane).mean() / plane.mean() > 0.95
    assert np.isnan(soft[~plane]).all()
    assert np.nanmax(soft) <= 1.0
    # The shadow is at its irradiance, lit pixels at 1; the paper's votes see no shadow.
    assert np.median(soft[shadow]) == pytest.approx(PARTIAL, abs=0.03)
    assert (soft[shadow] < 0.9).mean() > 0.9
    assert (soft[lit] > 0.95).mean() > 0.95
    assert (paper[shadow] == 1.0).mean() > 0.9


def test_soft_map_is_the_estimators_ratio_on_every_sample(partial) -> None:
    scene, color, reference = partial
    maps = SoftRatioMaps(scene.geometry, reference)
    ratio_map = maps(color)
    np.testing.assert_array_equal(
        ratio_map.delta, maps.ratio.to_map(maps.sampler(color).delta).delta
    )
    assert len(maps.sampler(color).delta) == len(maps.ratio.samples)


def test_dense_fills_the_soft_maps_unmatched(make_shadow_scene) -> None:
    scene = make_shadow_scene(ambient=PARTIAL, lonely=True)
    rng = np.random.default_rng(8)
    maps = ratio_maps(scene.geometry, scene.reference(rng=rng))
    color = scene.frame(1.0, rng=rng)
    sparse, dense = maps(color), maps(color, dense=True)
    assert sparse.unmatched[scene.lonely].mean() > 0.5
    assert dense.unmatched.sum() < 0.1 * sparse.unmatched.sum()
    assert dense.filled.any() and not sparse.filled.any()


@pytest.mark.parametrize("variant", [v for v in MAP_VARIANTS if v != "soft"])
def test_voting_variants_are_the_votes_own_map(partial, variant: str) -> None:
    scene, _, reference = partial
    maps = ratio_maps(scene.geometry, reference, variant)
    assert isinstance(maps, RatioEstimator) and maps.config.variant == variant


def test_unknown_variant_is_rejected(partial) -> None:
    scene, _, reference = partial
    with pytest.raises(ValueError, match="soft, paper"):
        ratio_maps(scene.geometry, reference, "hard")
