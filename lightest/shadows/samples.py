"""The receivers of the shadow maps: plane pixels at a working resolution."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lightest.recordings.registration import pixel_rays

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
        blocks = inliers[: h * factor, : w * factor].reshape(h, factor, w, factor)
        mask = blocks.all(axis=(1, 3))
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
