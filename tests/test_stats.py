"""Robust sigma: the scaled median absolute residual about zero."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.stats import MAD_TO_SIGMA, robust_sigma


def test_gaussian_noise_gives_its_sigma_despite_outliers() -> None:
    residuals = np.random.default_rng(0).normal(0.0, 0.2, 100_000)
    residuals[:5000] = 50.0
    assert robust_sigma(residuals) == pytest.approx(0.2, rel=0.1)


def test_known_values_and_options() -> None:
    residuals = np.array([-4.0, 1.0, -2.0, 3.0])
    assert robust_sigma(residuals) == MAD_TO_SIGMA * 2.5
    assert robust_sigma(residuals, upper_median=True) == MAD_TO_SIGMA * 3.0
    assert np.isnan(robust_sigma(np.array([1.0, np.nan])))
    assert robust_sigma(np.array([1.0, np.nan, -3.0]), ignore_nan=True) == MAD_TO_SIGMA * 2.0
