"""The matting Laplacian and the dense fill on images with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.linalg import eigsh

from lightest.ratio import dense_fill
from lightest.ratio.dense import matting_laplacian


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


def test_matting_laplacian_is_symmetric_psd_with_constants_in_its_kernel(rng) -> None:
    image = rng.random((12, 14, 3))
    laplacian = matting_laplacian(image, np.ones((12, 14), bool))
    assert abs(laplacian - laplacian.T).max() < 1e-12
    np.testing.assert_allclose(laplacian @ np.ones(12 * 14), 0.0, atol=1e-10)
    assert eigsh(laplacian, k=1, which="SA")[0][0] > -1e-8
    # Levin et al.: an alpha affine in the colors costs only eps |a|^2 per window.
    alpha = image.reshape(-1, 3) @ np.array([0.3, -0.2, 0.5]) + 0.1
    exact = matting_laplacian(image, np.ones((12, 14), bool), eps=1e-10)
    assert alpha @ (exact @ alpha) < 1e-6 < alpha @ (laplacian @ alpha)


def test_fill_interpolates_on_a_flat_image(rng) -> None:
    image = 0.5 + 0.01 * rng.standard_normal((20, 40, 3))
    alpha = np.full((20, 40), np.nan, np.float32)
    alpha[:, :10], alpha[:, 30:] = 0.2, 1.0
    row = dense_fill(alpha, image)[10]
    assert (np.diff(row[9:31]) > -0.05).all()  # rises from 0.2 to 1 across the gap
    assert row[20] == pytest.approx(0.6, abs=0.15)


def test_fill_follows_an_edge_of_the_image(rng) -> None:
    image = np.full((20, 40, 3), 0.6)
    image[:, :20] = 0.2  # the shadow edge, visible in the frame
    image += 0.01 * rng.standard_normal(image.shape)
    alpha = np.full((20, 40), np.nan, np.float32)
    alpha[:, :10], alpha[:, 30:] = 0.2, 1.0
    filled = dense_fill(alpha, image)
    np.testing.assert_allclose(filled[:, 10:19], 0.2, atol=0.05)
    np.testing.assert_allclose(filled[:, 21:30], 1.0, atol=0.05)


def test_fill_only_where_asked(rng) -> None:
    image = rng.random((10, 10, 3))
    alpha = np.full((10, 10), 0.5, np.float32)
    alpha[2:5, 2:5] = np.nan
    alpha[8:, 8:] = np.nan
    where = np.zeros((10, 10), bool)
    where[:6, :6] = True
    filled = dense_fill(alpha, image, where=where)
    assert np.isfinite(filled[2:5, 2:5]).all() and np.isnan(filled[8:, 8:]).all()
    known = np.full((4, 4), 0.3, np.float32)
    np.testing.assert_array_equal(dense_fill(known, image[:4, :4]), known)  # nothing to fill
