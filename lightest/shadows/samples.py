"""The receivers of the shadow maps: plane pixels at a working resolution."""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lightest.camera import pixel_rays
from lightest.pooling import block_pooling

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.interfaces import Intrinsics


@dataclass(frozen=True)
class PlaneSamples:
    """Plane pixels of the color image reduced ``factor`` x ``factor`` blocks at a time.

    ``mask``: (h, w) bool, the blocks entirely on the plane (h, w = H // factor, W // factor);
    sample i is the i-th True pixel of ``mask`` in row-major order, so per-frame maps reduced
    by the same blocks give their samples as ``reduced[mask]``. ``points``: (N, 3) float32,
    where the ray through each block centre meets the plane (camera frame, metres).
    ``intrinsics``: the camera at the working resolution (block centres are its pixel centres).
    """

    mask: npt.NDArray[np.bool_]
    points: npt.NDArray[np.float32]
    intrinsics: Intrinsics
    factor: int

    def __len__(self) -> int:
        return len(self.points)

    @property
    def pixels(self) -> npt.NDArray[np.int64]:
        """(N, 2) working-resolution (row, column) of every sample."""
        return np.argwhere(self.mask)


def plane_samples(
    inliers: npt.NDArray[np.bool_],
    intrinsics: Intrinsics,
    normal: npt.ArrayLike,
    offset: float,
    *,
    factor: int = 2,
    mask: npt.NDArray[np.bool_] | None = None,
) -> PlaneSamples:
    """Samples of the plane ``normal . x + offset = 0`` at 1/``factor`` of the color resolution.

    ``inliers``: (H, W) bool plane pixels of the color image described by ``intrinsics``.
    ``mask``: the (H // factor, W // factor) working pixels to sample, when another stage
    (the ratio maps) has chosen them; default the blocks entirely on the plane.
    """
    if inliers.shape != (intrinsics.height, intrinsics.width):
        camera = (intrinsics.height, intrinsics.width)
        msg = f"inliers {inliers.shape} do not match the camera {camera}"
        raise ValueError(msg)
    if factor < 1:
        msg = f"factor must be a positive integer, got {factor}"
        raise ValueError(msg)
    h, w = intrinsics.height // factor, intrinsics.width // factor
    if mask is None:
        mask = block_pooling(inliers, factor).mask
    elif mask.shape != (h, w):
        msg = f"mask {mask.shape} does not match the working resolution {(h, w)}"
        raise ValueError(msg)
    working = dataclasses.replace(intrinsics.scaled(1.0 / factor), width=w, height=h)
    rays = pixel_rays(working)[mask].astype(np.float64)
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    with np.errstate(divide="ignore"):
        depth = -float(offset) / (rays @ n)
    if not np.all(np.isfinite(depth) & (depth > 0)):
        msg = "plane pixels whose rays miss the plane: inliers and plane disagree"
        raise ValueError(msg)
    points = (rays * depth[:, None]).astype(np.float32)
    return PlaneSamples(mask=mask, points=points, intrinsics=working, factor=factor)


def edge_band(
    mask: npt.NDArray[np.bool_], shadow: npt.NDArray[np.bool_], width: int
) -> npt.NDArray[np.bool_]:
    """(N,) samples within ``width`` samples of the edge of an (N,) ``shadow`` over the True
    pixels of the (h, w) ``mask`` (in row-major order), on either side of it."""
    image = np.zeros(mask.shape, dtype=np.uint8)
    image[mask] = shadow
    kernel = np.ones((2 * width + 1, 2 * width + 1), dtype=np.uint8)
    return (cv2.dilate(image, kernel) != cv2.erode(image, kernel))[mask]


def signed_distance(
    mask: npt.NDArray[np.bool_], shadow: npt.NDArray[np.bool_], *, reach: int | None = None
) -> npt.NDArray[np.float32]:
    """(N,) Euclidean distance in samples from each of the True pixels of the (h, w) ``mask``
    (row-major) to the edge of the (N,) ``shadow``: negative inside it, positive outside,
    +-0.5 on either side of the edge. Pixels off the mask count as lit. With ``reach``, the
    distances are those within ``reach`` samples of the edge, the rest clipped to
    ``+-(reach + 1)``: computed on the shadow's bounding box alone, several times cheaper,
    and by the 5 x 5 mask, within 0.13 samples of the exact distances there and twice as
    fast (an edge model's six transforms: 0.6 ms less; the motion recordings' lights where
    the exact ones put them, to a centimetre)."""
    image = np.zeros(mask.shape, dtype=np.uint8)
    image[mask] = shadow
    out = np.full(mask.shape, np.inf if reach is None else reach + 1.0, dtype=np.float32)
    box: tuple[slice, slice] = (slice(None), slice(None))
    if reach is not None:
        rows, cols = np.nonzero(image.any(axis=1))[0], np.nonzero(image.any(axis=0))[0]
        if not len(rows):
            return out[mask]
        margin = reach + 2
        box = (
            slice(max(0, rows[0] - margin), rows[-1] + margin + 1),
            slice(max(0, cols[0] - margin), cols[-1] + margin + 1),
        )
    crop = image[box]
    metric = cv2.DIST_MASK_PRECISE if reach is None else cv2.DIST_MASK_5
    outside = cv2.distanceTransform(1 - crop, cv2.DIST_L2, metric)
    inside = cv2.distanceTransform(crop, cv2.DIST_L2, metric)
    # A lit pixel next to the shadow is 1 from its nearest shadowed pixel, and half a sample
    # off the edge between them: likewise inside.
    near = np.where(crop, 0.5 - inside, outside - 0.5)
    if reach is not None:
        near = np.clip(near, -reach - 1.0, reach + 1.0)
    out[box] = near
    return out[mask]


def interior(mask: npt.NDArray[np.bool_], width: int) -> npt.NDArray[np.bool_]:
    """(N,) True pixels of the (h, w) ``mask`` more than ``width`` samples from its border:
    an edge there may be the border's, not a shadow's."""
    kernel = np.ones((2 * width + 1, 2 * width + 1), dtype=np.uint8)
    return cv2.erode(mask.astype(np.uint8), kernel, borderValue=0)[mask].astype(bool)


@dataclass(frozen=True)
class SampleGrid:
    """Where the working samples lie on their image grid: what operations on them that need
    neighbours (edges, distances) go through. ``mask``: (h, w) bool, sample i the i-th True
    pixel in row-major order."""

    mask: npt.NDArray[np.bool_]

    def edge_band(self, shadow: npt.NDArray[np.bool_], width: int) -> npt.NDArray[np.bool_]:
        """See :func:`edge_band`."""
        return edge_band(self.mask, shadow, width)

    def signed_distance(
        self, shadow: npt.NDArray[np.bool_], *, reach: int | None = None
    ) -> npt.NDArray[np.float32]:
        """See :func:`signed_distance`."""
        return signed_distance(self.mask, shadow, reach=reach)

    def touching(self, pixels: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
        """(N,) samples with one of the (N,) ``pixels`` among their eight neighbours or
        themselves."""
        image = np.zeros(self.mask.shape, dtype=np.uint8)
        image[self.mask] = pixels
        return cv2.dilate(image, np.ones((3, 3), dtype=np.uint8))[self.mask].astype(bool)

    def interior(self, width: int) -> npt.NDArray[np.bool_]:
        """See :func:`interior`."""
        return interior(self.mask, width)

    @functools.cached_property
    def pixels(self) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        """Each sample's row and column: kept, as every edge model needs them (finding
        them in the mask took 0.4 ms of an edge model's 3.4)."""
        rows, cols = np.nonzero(self.mask)
        return rows, cols
