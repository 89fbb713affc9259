"""Illumination-ratio maps per frame (Jiddi et al., section 3.1), exposure-robust variants.

:class:`RatioEstimator` does everything that depends only on the static scene once: the
working-resolution plane samples, their reference colors and partner table, and the map
from color pixels to samples. Per frame it decodes the plane samples and votes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar, cast

import cv2
import numpy as np
from scipy import ndimage

from lightest.color import (
    LUMINANCE_WEIGHTS,
    SRGB_TABLE,
    lightness,
    luminance,
    luminance_of_lightness,
    srgb8_to_linear,
    srgb_to_lab,
)
from lightest.geometry import GeometryError
from lightest.ratio.dense import fill_samples
from lightest.ratio.pairs import albedo_pairs, random_partners
from lightest.ratio.voting import brighter_partner_votes, exposure_gain, ratio_of_ratios_votes

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.geometry import SceneGeometry
    from lightest.ratio.pairs import PairTable

ScalarT = TypeVar("ScalarT", bound=np.generic)

#: ``paper``: eqs. 2-3 verbatim on the frame's L*; ``gain``: the same votes on L* of the
#: frame divided by its robust gain to the reference, ratios in linear luminance (the
#: default: the most accurate on synthetic recordings with 2-3x exposure swings, and its
#: ratio is the physical one the light solver needs); ``ratio``: Wehrwein et al.'s
#: ratio-of-ratios votes (exposure cancels exactly; T = 3 misses shadows of weak lights).
VARIANTS = ("paper", "gain", "ratio")


@dataclass(frozen=True)
class RatioConfig:
    """Options of the ratio maps; defaults are the papers' values where they give one.

    ``eps_r``/``eps_l``: CIELAB thresholds of Jiddi et al.; ``partners``: K per pixel;
    ``min_vote_fraction``: fraction of partners that must vote for a pixel to be shadowed
    (0.5: a lit pixel dimmer than the brightest part of the plane, under a near point
    light's falloff, is not voted shadowed by that minority);
    ``threshold``/``confidence``: T and c0 of Wehrwein et al.; ``scale``: working resolution
    relative to the color image.
    """

    variant: str = "gain"
    eps_r: float = 2.5
    eps_l: float = 10.0
    partners: int = 16
    min_vote_fraction: float = 0.5
    threshold: float = 3.0
    confidence: float = 0.25
    scale: float = 0.5

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            msg = f"unknown ratio variant {self.variant!r} (choose from {', '.join(VARIANTS)})"
            raise ValueError(msg)
        if not 0 < self.scale <= 1:
            msg = f"scale must be in (0, 1], got {self.scale}"
            raise ValueError(msg)


@dataclass(frozen=True)
class RatioMap:
    """One frame's illumination ratios on the color pixel grid.

    ``delta``: (H, W) float32, 1 for fully lit plane pixels, below 1 in shadow, NaN off the
    plane or where no estimate exists. Masks (H, W) bool: ``plane``, ``occluders``,
    ``background`` (as in the geometry), ``unmatched`` (plane pixels with NaN delta) and
    ``filled`` (plane pixels whose delta comes from the dense fill, not from votes).
    """

    delta: npt.NDArray[np.float32]
    plane: npt.NDArray[np.bool_]
    occluders: npt.NDArray[np.bool_]
    background: npt.NDArray[np.bool_]
    unmatched: npt.NDArray[np.bool_]
    filled: npt.NDArray[np.bool_]


class RatioEstimator:
    """Ratio maps of the frames of one static scene.

    ``geometry``: the scene's plane and masks; ``reference``: (H, W, 3) sRGB in [0, 255]
    (any dtype; the mean of near-ambient frames). Call with (H, W, 3) uint8 RGB frames.
    Raises :class:`~lightest.geometry.GeometryError` if the plane vanishes at the working
    resolution, ``ValueError`` for a reference of another size.
    """

    def __init__(
        self,
        geometry: SceneGeometry,
        reference: npt.NDArray[np.floating],
        *,
        config: RatioConfig | None = None,
        rng: np.random.Generator | int | None = 0,
    ) -> None:
        self.config = config = config or RatioConfig()
        self.geometry = geometry
        plane = geometry.plane.inliers
        h, w = plane.shape
        if reference.shape != (h, w, 3):
            msg = f"reference image {reference.shape} does not match the geometry ({h}, {w}, 3)"
            raise ValueError(msg)
        self.shape = (h, w)
        self.work_size = (max(1, round(w * config.scale)), max(1, round(h * config.scale)))
        # Samples: working pixels entirely on the plane, so no occluder color leaks in.
        coverage = cv2.resize(
            plane.astype(np.float32), self.work_size, interpolation=cv2.INTER_AREA
        )
        work_plane = coverage >= 0.999
        self.work_plane = work_plane
        self.samples = np.flatnonzero(work_plane)
        if self.samples.size < 2:
            msg = f"the plane has no area at the working resolution {self.work_size}"
            raise GeometryError(msg)
        small_ref = cast(
            "npt.NDArray[np.float32]",
            cv2.resize(
                np.asarray(reference, dtype=np.float32),
                self.work_size,
                interpolation=cv2.INTER_AREA,
            ),
        ).reshape(-1, 3)[self.samples]
        self.reference_luminance = luminance(small_ref)
        self.reference_linear = srgb8_to_linear(small_ref)
        if config.variant == "ratio":
            self.table = random_partners(len(self.samples), k=config.partners, rng=rng)
        else:
            self.table = albedo_pairs(
                srgb_to_lab(small_ref), eps_r=config.eps_r, k=config.partners, rng=rng
            )
        self._nearest = self._nearest_samples(work_plane)

    def _nearest_samples(self, work_plane: npt.NDArray[np.bool_]) -> npt.NDArray[np.intp]:
        """(h, w) index of the sample nearest each working pixel (itself on samples)."""
        position = np.zeros(work_plane.size, dtype=np.intp)
        position[self.samples] = np.arange(self.samples.size)
        _, (iy, ix) = ndimage.distance_transform_edt(~work_plane, return_indices=True)
        return position.reshape(work_plane.shape)[iy, ix]

    def upsample(self, sample_values: npt.NDArray[ScalarT]) -> npt.NDArray[ScalarT]:
        """(H, W) color-resolution image of (N,) sample values: each pixel takes the value of
        the sample covering it, or of the nearest sample (plane edges). Off-plane is garbage."""
        # Any: booleans go through OpenCV as uint8 and come back as booleans.
        grid: npt.NDArray[Any] = sample_values[self._nearest]
        if grid.dtype == np.bool_:
            grid = grid.view(np.uint8)
        full: npt.NDArray[Any] = cv2.resize(grid, self.shape[::-1], interpolation=cv2.INTER_NEAREST)
        return full.astype(bool) if sample_values.dtype == np.bool_ else full

    def sample_linear(self, color: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
        """(N, 3) float32 linear RGB of the plane samples in a frame (per-channel ratios)."""
        linear = cv2.LUT(self._small(color), SRGB_TABLE.reshape(1, 256, 1))
        # take() copies whole rows, several times faster than fancy indexing here.
        return np.take(linear.reshape(-1, 3), self.samples, axis=0)

    def _small(self, color: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
        if color.shape != (*self.shape, 3):
            msg = f"frame {color.shape} does not match the geometry {(*self.shape, 3)}"
            raise ValueError(msg)
        small = cv2.resize(color, self.work_size, interpolation=cv2.INTER_AREA)
        return cast("npt.NDArray[np.uint8]", small)

    def voted_ratios(self, color: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
        """(N,) float32 illumination ratios of the plane samples by the votes alone (NaN: no
        estimate)."""
        return self.ratios(self.sample_linear(color))

    def ratios(
        self, linear: npt.NDArray[np.float32], table: PairTable | None = None
    ) -> npt.NDArray[np.float32]:
        """Ratios of the samples' (N, 3) linear RGB (:meth:`sample_linear`), for callers
        that also need the colors, so a frame is reduced once. ``table``: a
        :meth:`~lightest.ratio.pairs.PairTable.subset` of :attr:`table`, to vote on its
        samples alone (the ratios of its columns)."""
        cfg = self.config
        table = self.table if table is None else table
        y = (linear @ LUMINANCE_WEIGHTS.astype(np.float32)).astype(np.float32)
        if cfg.variant == "ratio":
            reference = self.reference_luminance
            with np.errstate(invalid="ignore", divide="ignore"):
                shading = np.where(reference > 1e-3, y / reference, np.nan).astype(np.float32)
            delta, _ = ratio_of_ratios_votes(
                shading,
                table,
                threshold=cfg.threshold,
                confidence=cfg.confidence,
            )
            return delta
        if cfg.variant == "paper":
            value = lightness(y)
            threshold = table.own(value) + np.float32(cfg.eps_l)
        else:
            # eps_L applies at the reference's exposure; the ratio stays in linear light.
            gain = np.float32(exposure_gain(y, self.reference_luminance))
            value = y
            threshold = gain * luminance_of_lightness(
                lightness(table.own(y) / gain) + np.float32(cfg.eps_l)
            )
        return brighter_partner_votes(
            value, threshold, table, min_vote_fraction=cfg.min_vote_fraction
        )

    def to_map(
        self, sample_delta: npt.NDArray[np.float32], *, filled: npt.NDArray[np.bool_] | None = None
    ) -> RatioMap:
        """A full-resolution :class:`RatioMap` of (N,) sample ratios."""
        geometry = self.geometry
        plane = geometry.plane.inliers
        delta = self.upsample(sample_delta)
        np.copyto(delta, np.float32(np.nan), where=~plane)
        return RatioMap(
            delta=delta,
            plane=plane,
            occluders=geometry.occluders,
            background=geometry.background,
            unmatched=plane & np.isnan(delta),
            filled=np.zeros(self.shape, dtype=bool) if filled is None else filled & plane,
        )

    def __call__(self, color: npt.NDArray[np.uint8], *, dense: bool = False) -> RatioMap:
        """The ratio map of one (H, W, 3) uint8 RGB frame; ``dense``: matting-Laplacian fill."""
        return self.map_of(self.voted_ratios(color), color, dense=dense)

    def map_of(
        self,
        sample_delta: npt.NDArray[np.float32],
        color: npt.NDArray[np.uint8],
        *,
        dense: bool = False,
    ) -> RatioMap:
        """The map of (N,) sample ratios of frame ``color``, by :meth:`to_map`; ``dense``:
        their NaN filled by the matting Laplacian of ``color``."""
        if not dense:
            return self.to_map(sample_delta)
        filled = fill_samples(sample_delta, self, color)
        return self.to_map(filled, filled=self.upsample(np.isnan(sample_delta) & ~np.isnan(filled)))
