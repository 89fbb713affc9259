"""Dense ratio maps: propagate voted ratios to unvoted plane pixels (Wehrwein et al. 4.1).

The matting Laplacian of Levin et al. (closed-form matting) makes the solution locally an
affine function of the frame's colors, so filled values follow the shadow edges visible in
the frame. It is solved on a band around the unknown pixels only, at the working resolution
of the votes: ``(L + lambda D + mu I) alpha = lambda D alpha_hat + mu``, the small ``mu``
pulling regions no vote reaches towards "lit".
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import cv2
import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.ratio.estimator import RatioEstimator


def matting_laplacian(
    image: npt.NDArray[np.floating],
    centres: npt.NDArray[np.bool_],
    *,
    eps: float = 1e-5,
) -> sparse.csr_matrix:
    """Levin et al.'s matting Laplacian (H*W, H*W) of (H, W, 3) ``image`` in [0, 1].

    Only the 3x3 windows centred on ``centres`` (H, W) contribute; windows touching the
    image border are skipped. ``eps`` regularizes the window color covariances.
    """
    h, w = centres.shape
    inner = np.zeros_like(centres)
    inner[1:-1, 1:-1] = centres[1:-1, 1:-1]
    cy, cx = np.nonzero(inner)
    dy, dx = np.divmod(np.arange(9), 3)
    rows = (cy[:, None] + dy - 1) * w + (cx[:, None] + dx - 1)  # (n, 9) pixel indices
    colors = np.asarray(image, dtype=np.float64).reshape(-1, 3)[rows]  # (n, 9, 3)
    mean = colors.mean(axis=1, keepdims=True)
    centred = colors - mean
    cov = np.einsum("nic,nid->ncd", centred, centred) / 9 + (eps / 9) * np.eye(3)
    weights = (1 + np.einsum("nic,ncd,njd->nij", centred, np.linalg.inv(cov), centred)) / 9
    values = np.eye(9)[None] - weights
    i = np.broadcast_to(rows[:, :, None], values.shape).ravel()
    j = np.broadcast_to(rows[:, None, :], values.shape).ravel()
    return sparse.coo_matrix((values.ravel(), (i, j)), shape=(h * w, h * w)).tocsr()


def dense_fill(
    alpha: npt.NDArray[np.floating],
    image: npt.NDArray[np.floating],
    *,
    where: npt.NDArray[np.bool_] | None = None,
    band: int = 8,
    weight: float = 100.0,
    prior: float = 1e-4,
    eps: float = 1e-5,
) -> npt.NDArray[np.float32]:
    """(H, W) float32 ``alpha`` with its NaN pixels inside ``where`` filled (default: all).

    The solve covers the pixels within ``band`` of those to fill, guided by the (H, W, 3)
    ``image`` in [0, 1]; known (finite) values there constrain it with ``weight`` (lambda),
    other NaN pixels are free; ``prior`` (mu) pulls towards 1 where nothing is known.
    """
    alpha = np.asarray(alpha, dtype=np.float32)
    unknown = np.isnan(alpha)
    wanted = unknown if where is None else unknown & where
    if not wanted.any() or unknown.all():
        return alpha.copy()
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band + 1, 2 * band + 1))
    region = cv2.dilate(wanted.astype(np.uint8), kernel).astype(bool)
    centres = cv2.erode(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    laplacian = matting_laplacian(image, centres, eps=eps)
    variables = np.flatnonzero(region)
    system = laplacian[variables][:, variables]
    known = ~unknown.ravel()[variables]
    target = np.where(known, alpha.ravel()[variables], 0.0)
    diagonal = weight * known + prior
    solution = spsolve((system + sparse.diags(diagonal)).tocsc(), weight * known * target + prior)
    out = alpha.copy()
    filled = wanted.ravel()[variables]
    out.flat[variables[filled]] = np.clip(solution[filled], 0.0, 1.0)
    return out


def fill_samples(
    sample_delta: npt.NDArray[np.float32], estimator: RatioEstimator, color: npt.NDArray[np.uint8]
) -> npt.NDArray[np.float32]:
    """(N,) sample ratios of ``estimator`` with the NaN ones filled from ``color``'s frame."""
    width, height = estimator.work_size
    grid = np.full(height * width, np.nan, dtype=np.float32)
    grid[estimator.samples] = sample_delta
    small = cv2.resize(color, estimator.work_size, interpolation=cv2.INTER_AREA)
    image = cast("npt.NDArray[np.uint8]", small) / 255.0
    filled = dense_fill(grid.reshape(height, width), image, where=estimator.work_plane)
    return filled.ravel()[estimator.samples]
