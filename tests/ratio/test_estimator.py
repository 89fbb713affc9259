"""Ratio maps of analytic shadowed textures: every variant, exposure changes, dense fill."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from lightest.geometry import GeometryError
from lightest.ratio import VARIANTS, RatioConfig, RatioEstimator


def _estimator(make_shadow_scene, variant: str, *, seed: int):
    """A textured shadow scene, the rng that drew its reference, and its ratio estimator."""
    scene = make_shadow_scene(160, ambient=0.25)
    rng = np.random.default_rng(seed)
    estimator = RatioEstimator(
        scene.geometry, scene.reference(rng=rng), config=RatioConfig(variant=variant)
    )
    return scene, rng, estimator


@pytest.mark.parametrize("variant", VARIANTS)
def test_cast_shadow_found_on_textured_plane(make_shadow_scene, variant: str) -> None:
    scene, rng, estimator = _estimator(make_shadow_scene, variant, seed=0)
    ratio = estimator(scene.frame(1.0, rng=rng))
    plane = scene.geometry.plane.inliers
    assert ratio.delta.dtype == np.float32 and ratio.delta.shape == plane.shape
    assert np.isnan(ratio.delta[~plane]).all()
    known = plane & np.isfinite(ratio.delta)
    assert known.sum() >= 0.95 * plane.sum()
    assert ((ratio.delta < 0.75) == scene.shadow)[known].mean() >= 0.98
    assert (ratio.delta[known & ~scene.shadow] == 1.0).mean() > 0.95
    np.testing.assert_array_equal(ratio.unmatched, plane & np.isnan(ratio.delta))
    assert ratio.occluders is scene.geometry.occluders


@pytest.mark.parametrize("variant", ["gain", "ratio"])
def test_linear_variants_measure_the_irradiance_ratio_at_any_exposure(
    make_shadow_scene, variant: str
) -> None:
    scene, rng, estimator = _estimator(make_shadow_scene, variant, seed=1)
    umbra = scene.shadow & scene.geometry.plane.inliers
    for gain in (0.45, 1.0, 1.7):
        delta = estimator(scene.frame(gain, rng=rng)).delta
        assert np.nanmedian(delta[umbra]) == pytest.approx(scene.ambient, abs=0.03)


@pytest.mark.parametrize("variant", VARIANTS)
def test_votes_on_a_subset_of_the_table_are_those_samples_votes(
    make_shadow_scene, variant: str
) -> None:
    scene, rng, estimator = _estimator(make_shadow_scene, variant, seed=3)
    linear = estimator.sample_linear(scene.frame(0.8, rng=rng))
    every = estimator.ratios(linear)
    picked = rng.choice(len(every), size=len(every) // 5, replace=False)
    table = estimator.table.subset(picked)
    np.testing.assert_array_equal(estimator.ratios(linear, table), every[picked])
    # A subset of a subset still names the samples of the whole table.
    inner = np.arange(0, len(picked), 3)
    np.testing.assert_array_equal(
        estimator.ratios(linear, table.subset(inner)), every[picked][inner]
    )
    assert (every[picked] < 1).any() and np.isnan(every).sum() < len(every)
    # Every column in order is the table itself: no copy to keep beside it.
    assert estimator.table.subset(np.arange(len(every))) is estimator.table


def test_paper_ratio_is_a_lightness_ratio(make_shadow_scene) -> None:
    scene, rng, estimator = _estimator(make_shadow_scene, "paper", seed=2)
    delta = estimator(scene.frame(1.0, rng=rng)).delta
    # L* compresses: a quarter of the light is far more than a quarter of the lightness.
    assert 0.4 < np.nanmedian(delta[scene.shadow]) < 0.7


def test_unmatched_colors_are_nan_until_dense_fill(make_shadow_scene) -> None:
    scene = make_shadow_scene(320, lonely=True)
    rng = np.random.default_rng(3)
    estimator = RatioEstimator(scene.geometry, scene.reference(rng=rng))
    frame = scene.frame(1.0, rng=rng)
    sparse = estimator(frame)
    lonely = scene.lonely
    inner = ndimage.binary_erosion(lonely, np.ones((3, 3)), iterations=2)
    assert sparse.unmatched[inner].mean() > 0.75  # a few random colors meet a match
    near = ndimage.binary_dilation(lonely, np.ones((3, 3)), iterations=2)
    assert not sparse.unmatched[~near].any()  # blocks straddling the patch edge mix colors
    assert not sparse.filled.any()
    dense = estimator(frame, dense=True)
    assert np.isfinite(dense.delta[lonely]).all() and not dense.unmatched.any()
    np.testing.assert_array_equal(dense.filled, sparse.unmatched)
    np.testing.assert_array_equal(dense.delta[~near], sparse.delta[~near])
    shadowed, lit = sparse.unmatched & scene.shadow, sparse.unmatched & ~scene.shadow
    assert shadowed.sum() > 50 and lit.sum() > 50
    # Random colors give the matting model little to follow: only the ordering is firm.
    assert np.mean(dense.delta[shadowed]) < np.mean(dense.delta[lit]) - 0.15
    assert ((dense.delta[lonely] >= 0) & (dense.delta[lonely] <= 1)).all()


def test_frames_and_references_of_another_size_are_rejected(make_shadow_scene) -> None:
    scene = make_shadow_scene(160)
    rng = np.random.default_rng(4)
    reference = scene.reference(rng=rng)
    with pytest.raises(ValueError, match="reference"):
        RatioEstimator(scene.geometry, reference[:-1])
    estimator = RatioEstimator(scene.geometry, reference)
    with pytest.raises(ValueError, match="frame"):
        estimator(scene.frame(rng=rng)[:, :-1])
    with pytest.raises(ValueError, match="variant"):
        RatioConfig(variant="best")


def test_plane_without_area_at_working_resolution_raises(make_shadow_scene) -> None:
    scene = make_shadow_scene(160)
    thin = np.zeros_like(scene.geometry.plane.inliers)
    thin[::2, 40] = True  # one pixel wide: no 2x2 block is all plane
    geometry = replace(scene.geometry, plane=replace(scene.geometry.plane, inliers=thin))
    with pytest.raises(GeometryError, match="working resolution"):
        RatioEstimator(geometry, scene.reference(rng=np.random.default_rng(6)))
