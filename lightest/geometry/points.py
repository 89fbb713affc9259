"""Organized point clouds and normals on the pixel grid (no per-pixel Python loops).

Everything stays organized as (H, W, 3) arrays in the color camera optical frame (x right,
y down, z forward, metres) with NaN where depth is missing, so masks computed here index the
color image directly.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from lightest.camera import pixel_rays
from lightest.geometry.errors import GeometryError

if TYPE_CHECKING:
    from collections.abc import Iterable

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics

#: Depth frames whose median gives the static geometry (the first ones of the chosen range).
GEOMETRY_FRAMES = 15


def average_depth(
    depths: Iterable[npt.NDArray[np.floating]],
    *,
    method: str = "median",
    min_share: float = 0.5,
) -> npt.NDArray[np.float32]:
    """Per-pixel nan-aware ``median`` or ``mean`` of (H, W) depths in metres (0/NaN invalid).

    Averaging several frames suppresses the per-frame noise and holes of the sensor before
    the one-time geometry. Returns (H, W) float32, NaN where fewer than ``min_share`` of the
    frames have depth: flying pixels at a depth edge land, frame after frame, on other color
    pixels of the space the depth camera cannot see behind the edge, and where they are all
    a pixel ever gets, their median is a point in mid-air (a halo beside tall objects, whose
    walls would cast shadows nothing casts).
    """
    stack = [np.where(np.asarray(d) > 0, d, np.nan).astype(np.float32) for d in depths]
    if not stack:
        msg = "no depth frames to average"
        raise GeometryError(msg)
    shapes = {d.shape for d in stack}
    if len(shapes) != 1 or len(stack[0].shape) != 2:
        msg = f"depth frames must share one (H, W) shape, got {sorted(shapes)}"
        raise GeometryError(msg)
    cube = np.stack(stack)
    valid = np.isfinite(cube).sum(axis=0) >= max(1.0, min_share * len(cube))
    out = np.full(cube.shape[1:], np.nan, dtype=np.float32)
    if method == "median":
        out[valid] = np.nanmedian(cube[:, valid], axis=0)
    elif method == "mean":
        out[valid] = np.nanmean(cube[:, valid], axis=0)
    else:
        msg = f"unknown depth averaging method {method!r} (median or mean)"
        raise ValueError(msg)
    return out


def organized_points(
    depth: npt.NDArray[np.floating], intrinsics: Intrinsics
) -> npt.NDArray[np.float32]:
    """(H, W, 3) float32 points of an (H, W) depth in metres registered to ``intrinsics``.

    Lens distortion is removed from the rays; invalid depth (0, NaN, negative) gives NaN.
    """
    depth = np.asarray(depth, dtype=np.float32)
    if depth.shape != (intrinsics.height, intrinsics.width):
        msg = (
            f"depth {depth.shape[::-1]} does not match the camera "
            f"{intrinsics.width}x{intrinsics.height}"
        )
        raise GeometryError(msg)
    z = np.where(depth > 0, depth, np.nan).astype(np.float32)
    return pixel_rays(intrinsics) * z[..., None]


def nan_box_mean(values: npt.NDArray[np.float32], size: int) -> npt.NDArray[np.float32]:
    """Mean of the finite values of (H, W[, C]) in a ``size`` x ``size`` window (NaN if none)."""
    finite = np.isfinite(values)
    if values.ndim == 3:
        finite = np.all(finite, axis=2, keepdims=True)
    weights = finite.astype(np.float32)
    filled = np.where(finite, values, 0).astype(np.float32)
    kwargs: dict[str, Any] = {
        "ksize": (size, size),
        "normalize": False,
        "borderType": cv2.BORDER_CONSTANT,
    }
    total = cv2.boxFilter(filled, -1, **kwargs)
    count = cv2.boxFilter(weights[..., 0] if values.ndim == 3 else weights, -1, **kwargs)
    if values.ndim == 3:
        count = count[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = total / count
    out[np.broadcast_to(count, out.shape) < 0.5] = np.nan
    return out.astype(np.float32)


def block_mean(values: npt.NDArray[np.float32], factor: int) -> npt.NDArray[np.float32]:
    """Nan-aware mean over ``factor`` x ``factor`` blocks: (H, W, C) -> (H//f, W//f, C)."""
    if factor == 1:
        return values
    h, w = values.shape[0] // factor, values.shape[1] // factor
    blocks = values[: h * factor, : w * factor].reshape(h, factor, w, factor, -1)
    finite = np.isfinite(blocks).all(axis=-1, keepdims=True)
    count = finite.sum(axis=(1, 3))
    total = np.where(finite, blocks, 0).sum(axis=(1, 3), dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (total / count).astype(np.float32)
    # A block needs half its pixels: fewer means an edge, a hole or flying pixels.
    out[(count < (factor * factor + 1) // 2)[..., 0]] = np.nan
    return out.reshape(h, w, *values.shape[2:])


def organized_normals(
    points: npt.NDArray[np.float32], *, smooth: int = 5, step: int = 2
) -> npt.NDArray[np.float32]:
    """Unit normals (H, W, 3) float32 facing the camera, NaN where they cannot be computed.

    The cross product of central differences (``step`` pixels each way) of the points
    box-smoothed over ``smooth`` pixels: smoothing keeps a plane planar, so on planes the
    normal is exact and the sensor noise averages out.
    """
    smoothed = nan_box_mean(points, smooth) if smooth > 1 else points
    du = np.full_like(smoothed, np.nan)
    dv = np.full_like(smoothed, np.nan)
    du[:, step:-step] = smoothed[:, 2 * step :] - smoothed[:, : -2 * step]
    dv[step:-step] = smoothed[2 * step :] - smoothed[: -2 * step]
    normals = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals /= np.linalg.norm(normals, axis=2, keepdims=True)
        facing = np.sum(normals * points, axis=2) > 0
    normals[facing] *= -1
    normals[~np.isfinite(points).all(axis=2)] = np.nan
    return normals.astype(np.float32)
