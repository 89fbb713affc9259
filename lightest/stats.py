"""Robust statistics shared by the plane fit and the solver."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

#: MAD to standard deviation under Gaussian noise.
MAD_TO_SIGMA = 1.4826


def robust_sigma(
    residuals: npt.ArrayLike, *, ignore_nan: bool = False, upper_median: bool = False
) -> float:
    """Standard deviation of Gaussian noise from its ``residuals``, robust to outliers:
    ``MAD_TO_SIGMA`` times the median absolute residual.

    The residuals are taken about zero, not about their own median: every caller's model
    (a plane, a fit with an ambient column, a change from an anchor) already centres them.
    ``ignore_nan``: NaN residuals do not count. ``upper_median``: the upper median of an even
    count, by a single partition (faster on large arrays).
    """
    deviations = np.abs(np.asarray(residuals))
    if upper_median:
        middle = len(deviations) // 2
        return MAD_TO_SIGMA * float(np.partition(deviations, middle)[middle])
    median = np.nanmedian if ignore_nan else np.median
    return MAD_TO_SIGMA * float(median(deviations))
