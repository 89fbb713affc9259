"""Illumination-ratio maps: texture-free shadow maps of the main plane, one per frame.

A :class:`RatioEstimator` holds what is static (plane samples, reference colors, partner
tables) and turns each frame into a :class:`RatioMap` in a few milliseconds; the optional
dense fill propagates ratios to unvoted pixels with the matting Laplacian.
"""

from __future__ import annotations

from lightest.ratio.dense import dense_fill
from lightest.ratio.drawing import ratio_image, save_npy, save_png
from lightest.ratio.estimator import VARIANTS, RatioConfig, RatioEstimator
from lightest.ratio.pairs import PairTable, random_partners
from lightest.ratio.reference import (
    IMAGE_SUFFIXES,
    find_reference_frames,
    load_reference_image,
    mean_color,
)
from lightest.ratio.voting import ratio_of_ratios_votes

__all__ = [
    "IMAGE_SUFFIXES",
    "VARIANTS",
    "PairTable",
    "RatioConfig",
    "RatioEstimator",
    "dense_fill",
    "find_reference_frames",
    "load_reference_image",
    "mean_color",
    "random_partners",
    "ratio_image",
    "ratio_of_ratios_votes",
    "save_npy",
    "save_png",
]
