"""Illumination-ratio maps: texture-free shadow maps of the main plane, one per frame.

A :class:`RatioEstimator` holds what is static (plane samples, reference colors, partner
tables) and turns each frame into a :class:`RatioMap` of its votes in a few milliseconds;
:class:`SoftRatioMaps` into one of the light estimator's soft ratio (:func:`ratio_maps`
makes either); the optional dense fill propagates ratios to unvoted pixels with the
matting Laplacian.
"""

from __future__ import annotations

from lightest.ratio.dense import dense_fill
from lightest.ratio.drawing import ratio_image, save_npy, save_png
from lightest.ratio.estimator import VARIANTS, RatioConfig, RatioEstimator
from lightest.ratio.maps import DEFAULT_MAP_VARIANT, MAP_VARIANTS, SoftRatioMaps, ratio_maps
from lightest.ratio.pairs import PairTable, random_partners
from lightest.ratio.reference import (
    IMAGE_SUFFIXES,
    find_reference_frames,
    load_reference_image,
    mean_color,
)
from lightest.ratio.voting import ratio_of_ratios_votes

__all__ = [
    "DEFAULT_MAP_VARIANT",
    "IMAGE_SUFFIXES",
    "MAP_VARIANTS",
    "VARIANTS",
    "PairTable",
    "RatioConfig",
    "RatioEstimator",
    "SoftRatioMaps",
    "dense_fill",
    "find_reference_frames",
    "load_reference_image",
    "mean_color",
    "random_partners",
    "ratio_image",
    "ratio_maps",
    "ratio_of_ratios_votes",
    "save_npy",
    "save_png",
]
