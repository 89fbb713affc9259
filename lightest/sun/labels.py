"""Shadow labels of the static scene points in each frame (Wehrwein et al., section 4).

The camera is static, so the "3D points" are the pixels of a regular sample grid with valid
depth and normals; a one-time pass over the stack gives each point's albedo proxy of eq. 2.
Per frame, the ratio-of-ratios votes of :func:`lightest.ratio.voting.ratio_of_ratios_votes`
against K random partners give the shadow score S = l / (l + s); exposure cancels in the
ratio of ratios.

The paper's proxy is the mean over the stack, which suits photo collections whose shadows
fall anywhere. A static camera's day sees the same ground shadowed for most of it (under
the objects), so the mean of those points sinks towards their shadow level and a shadow
there no longer differs by T from the sunlit ground. The proxy here is a high quantile of
the exposure-normalized luminance instead: each point's typical *sunlit* level.

The paper's T = 3 needs sunlit ground three times as bright as shadowed ground, which a
low sun under a bright sky never gives (sky share 0.5 at 20 degrees: lit ground 1.7 times
the shadowed, at 30 degrees about 2.2), so such frames got no labels at all and hence no
boundary; and under a high sun (contrast C about 6) it lets shadow votes reach sunlit points
up to n.L = (C / T - 1) / (C - 1), 0.2 (a 12 degree bias of the terminator). So a frame is
labeled at the highest of ``threshold`` and then ``fallback`` that labels ``min_coverage``
of the points: T = 4 where the contrast allows (n.L up to 0.1), lower only where it must.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import cv2
import numpy as np

from lightest.color import luminance_image
from lightest.geometry import block_mean, organized_normals, organized_points
from lightest.ratio import dense_fill, random_partners, ratio_of_ratios_votes

if TYPE_CHECKING:
    from collections.abc import Iterable

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics
    from lightest.ratio import PairTable

#: Linear luminance below which a point counts as black (its log stays finite).
LUMINANCE_FLOOR = 1e-6
#: Least length of a cell's mean unit normal: less means the normals in it disagree (a depth
#: edge or crease smeared by the normal estimate), which would pass for a curved surface.
MIN_NORMAL_AGREEMENT = 0.9
#: Every this many points, one is voted on to pick a frame's threshold (:class:`LabelConfig`).
PROBE_STRIDE = 8
#: Labels: sunlit, shadowed, unknown.
SUNLIT, SHADOW, UNLABELED = 1, -1, 0


@dataclass(frozen=True, kw_only=True)
class LabelConfig:
    """``partners`` K, ``threshold`` T and ``confidence`` c0 of the paper; ``albedo_quantile``
    of the exposure-normalized stack is the albedo proxy (None: the paper's mean);
    ``max_samples`` bounds the points (the grid stride follows), which bounds the O(N K) vote
    per frame."""

    partners: int = 1000
    threshold: float = 4.0
    #: Lower thresholds, tried in turn where ``threshold`` labels under ``min_coverage`` of
    #: the points (module docstring); the paper's T = 3 is the first.
    fallback: tuple[float, ...] = (3.0, 2.5, 2.0, 1.7)
    min_coverage: float = 0.8
    confidence: float = 0.15
    albedo_quantile: float | None = 0.9
    max_samples: int = 5000
    seed: int = 0


@dataclass(frozen=True)
class ScenePoints:
    """The static sample points: ``stride`` px grid cells of an (H, W) color image.

    ``index``: (N,) flat indices into the (H // stride, W // stride) grid; ``pixels``: (N, 2)
    int (x, y) of each cell centre in the color image; ``points``/``normals``: (N, 3) float64
    in the color camera frame (metres, unit normals facing the camera).
    """

    stride: int
    grid: tuple[int, int]
    index: npt.NDArray[np.intp]
    pixels: npt.NDArray[np.intp]
    points: npt.NDArray[np.float64]
    normals: npt.NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.index)


def grid_stride(width: int, height: int, max_samples: int) -> int:
    """Grid cell size (px) giving at most about ``max_samples`` cells."""
    return max(1, math.ceil(math.sqrt(width * height / max_samples)))


def cell_luminance(color: npt.NDArray[np.uint8], stride: int) -> npt.NDArray[np.float32]:
    """(H // stride * W // stride,) mean linear luminance of each cell of a uint8 frame."""
    gh, gw = color.shape[0] // stride, color.shape[1] // stride
    y = luminance_image(np.ascontiguousarray(color[: gh * stride, : gw * stride]))
    cells = cv2.resize(y, (gw, gh), interpolation=cv2.INTER_AREA)
    return cast("npt.NDArray[np.float32]", cells).ravel()


def scene_points(
    depth: npt.NDArray[np.floating], intrinsics: Intrinsics, *, max_samples: int = 5000
) -> ScenePoints:
    """Grid points of an (H, W) depth (metres, registered to color) with valid normals that
    agree within their cell (:data:`MIN_NORMAL_AGREEMENT`)."""
    stride = grid_stride(intrinsics.width, intrinsics.height, max_samples)
    points = organized_points(depth, intrinsics)
    normals = organized_normals(points)
    cell_points = block_mean(points, stride)
    cell_normals = block_mean(normals, stride)
    gh, gw = cell_points.shape[:2]
    flat_p = cell_points.reshape(-1, 3).astype(np.float64)
    flat_n = cell_normals.reshape(-1, 3).astype(np.float64)
    agreement = np.linalg.norm(flat_n, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        flat_n /= agreement[:, None]
    ok = np.isfinite(flat_p).all(axis=1) & np.isfinite(flat_n).all(axis=1)
    ok &= agreement >= MIN_NORMAL_AGREEMENT
    index = np.flatnonzero(ok)
    gy, gx = np.divmod(index, gw)
    pixels = np.stack([gx * stride + stride // 2, gy * stride + stride // 2], axis=1)
    return ScenePoints(stride, (gh, gw), index, pixels, flat_p[index], flat_n[index])


def albedo_proxy(
    stack: npt.NDArray[np.float32], *, quantile: float | None = 0.9
) -> npt.NDArray[np.float32]:
    """(N,) albedo proxy of an (F, N) luminance stack: the ``quantile`` over the frames after
    dividing each frame by its exposure gain (the median log ratio to the points' medians,
    robust because most points are sunlit most of the time), or the plain mean (None)."""
    if quantile is None or len(stack) == 0:
        return stack.mean(axis=0)
    log = np.log(np.maximum(stack.astype(np.float64), LUMINANCE_FLOOR))
    gain = np.median(log - np.median(log, axis=0), axis=1)
    return np.quantile(np.exp(log - gain[:, None]), quantile, axis=0).astype(np.float32)


class ShadowLabeler:
    """Labels per frame from the stack's mean luminance (the one-time pass).

    ``luminances``: (F, N) linear luminance of the points in every frame of the stack.
    """

    def __init__(
        self,
        luminances: Iterable[npt.NDArray[np.float32]],
        *,
        config: LabelConfig | None = None,
    ) -> None:
        self.config = config or LabelConfig()
        stack = np.asarray(list(luminances), dtype=np.float32)
        #: (N,) the albedo proxy.
        self.mean = albedo_proxy(stack, quantile=self.config.albedo_quantile)
        self.table: PairTable = random_partners(
            stack.shape[1], k=self.config.partners, rng=self.config.seed
        )
        #: The columns whose labels' coverage picks a frame's threshold.
        self.probe = self.table.subset(np.arange(0, stack.shape[1], PROBE_STRIDE))

    def scores(self, luminance: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """(N,) shadow scores S in [0, 1] of one frame (NaN where no vote was cast), at the
        first threshold of ``threshold`` and then ``fallback`` that labels ``min_coverage``
        of the points (else the last); the coverage is that of every
        :data:`PROBE_STRIDE`-th point, so a frame costs one vote of all points."""
        config = self.config
        with np.errstate(invalid="ignore", divide="ignore"):
            shading = (luminance / self.mean).astype(np.float32)
        shading[~(self.mean > 0)] = np.nan
        thresholds = (config.threshold, *config.fallback)
        for threshold in thresholds[:-1]:
            _, probe = ratio_of_ratios_votes(
                shading, self.probe, threshold=threshold, confidence=config.confidence
            )
            with np.errstate(invalid="ignore"):
                if np.mean(np.abs(probe - 0.5) > config.confidence) >= config.min_coverage:
                    break
        else:
            threshold = thresholds[-1]
        _, score = ratio_of_ratios_votes(
            shading, self.table, threshold=threshold, confidence=config.confidence
        )
        return score

    def labels(self, score: npt.NDArray[np.float32]) -> npt.NDArray[np.int8]:
        """(N,) int8 SUNLIT / SHADOW / UNLABELED: S beyond 0.5 +- c0 (NaN unlabeled)."""
        c0 = self.config.confidence
        out = np.zeros(score.shape, dtype=np.int8)
        out[score > 0.5 + c0] = SUNLIT
        out[score < 0.5 - c0] = SHADOW
        return out


def dense_shadow_map(
    points: ScenePoints,
    labels: npt.NDArray[np.int8],
    color: npt.NDArray[np.uint8],
) -> npt.NDArray[np.float32]:
    """(H // s, W // s) float32 soft sun map in [0, 1] (1 sunlit, 0 shadow) at the point
    grid (section 4.1, eq. 7).

    The sparse labels of the (H, W, 3) uint8 ``color`` frame constrain the matting-Laplacian
    fill of :func:`lightest.ratio.dense_fill`, which follows the frame's color edges; cells
    without a label or without depth are filled too. With no label at all the fill's prior
    holds everywhere: all sunlit.
    """
    gh, gw = points.grid
    s = points.stride
    alpha = np.full(gh * gw, np.nan, dtype=np.float32)
    known = labels != UNLABELED
    if not known.any():
        return np.ones((gh, gw), dtype=np.float32)
    alpha[points.index[known]] = (labels[known] == SUNLIT).astype(np.float32)
    image = cast(
        "npt.NDArray[np.uint8]",
        cv2.resize(color[: gh * s, : gw * s], (gw, gh), interpolation=cv2.INTER_AREA),
    )
    return dense_fill(alpha.reshape(gh, gw), image / 255.0)


def grid_to_pixels(
    grid_map: npt.NDArray[np.float32], stride: int, size: tuple[int, int]
) -> npt.NDArray[np.float32]:
    """(H, W) float32 of a (H // stride, W // stride) cell map, ``size`` = (W, H): bilinear
    between cell centres, the last cell's value over the columns and rows no cell covers."""
    gh, gw = grid_map.shape
    width, height = size
    up = cv2.resize(grid_map, (gw * stride, gh * stride), interpolation=cv2.INTER_LINEAR)
    padded = cv2.copyMakeBorder(
        up, 0, height - gh * stride, 0, width - gw * stride, cv2.BORDER_REPLICATE
    )
    return cast("npt.NDArray[np.float32]", padded)
