"""Depth-to-color registration: reproject every depth pixel into the color camera.

The rays of the depth pixels and the footprint geometry are computed once per recording;
per frame the work is one vectorized reprojection plus a z-buffered scatter, as
librealsense's ``align`` does (each depth pixel covers the color pixels its footprint
reaches, the nearest surface wins).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from lightest.camera import distort, pixel_rays

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.interfaces import Extrinsics, Intrinsics


class DepthRegistration:
    """Reprojects raw depth images of one depth camera into one color camera.

    ``depth_units``: metres per raw unit. Output: (H, W) float32 metres in the color
    camera, NaN where no depth pixel lands.

    Each depth point goes to its nearest color pixel (nearest surface wins); the color
    pixels between the splats of neighbouring depth pixels (the depth camera has fewer
    pixels) take the nearest depth around them, so the result has no sampling holes and
    foreground edges grow by at most one pixel, like librealsense's footprint splat.
    """

    def __init__(
        self,
        depth: Intrinsics,
        color: Intrinsics,
        depth_to_color: Extrinsics,
        *,
        depth_units: float,
    ) -> None:
        self.depth = depth
        self.color = color
        self.depth_to_color = depth_to_color
        self.depth_units = float(depth_units)
        self.identity = depth_to_color.is_identity and depth == color
        # A raw value r is z = r * units along the ray, so in the color camera the point is
        # r * (units R ray) + t; pixel coordinates fold in the focal lengths when undistorted.
        rotated = pixel_rays(depth).reshape(-1, 3) @ depth_to_color.rotation.T
        scale = np.array([color.fx, color.fy, 1.0]) if not color.distorted else np.ones(3)
        self._directions = [
            np.ascontiguousarray(rotated[:, i] * self.depth_units * scale[i], dtype=np.float32)
            for i in range(3)
        ]
        self._offset = (depth_to_color.translation * scale).astype(np.float32)
        # Gap between splats of neighbouring depth pixels, in color pixels.
        spacing = max(color.fx / depth.fx, color.fy / depth.fy)
        radius = max(1, int(np.ceil(spacing / 2)))
        self._fill_kernel = np.ones((2 * radius + 1, 2 * radius + 1), dtype=np.uint8)
        self._trash = color.width * color.height
        self._nan = np.full((color.height, color.width), np.nan, dtype=np.float32)

    def __call__(self, raw: npt.NDArray[np.generic]) -> npt.NDArray[np.float32]:
        if raw.shape != (self.depth.height, self.depth.width):
            msg = f"depth image {raw.shape} does not match intrinsics"
            raise ValueError(msg)
        values = raw.astype(np.float32, copy=False)
        if self.identity:
            out = values * np.float32(self.depth_units)
            out[~(out > 0)] = np.nan
            return out
        return self._reproject(values.ravel())

    def _reproject(self, raw: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        color = self.color
        (ax, ay, az), (tx, ty, tz) = self._directions, self._offset
        zc = raw * az + tz
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse = np.float32(1.0) / zc
            x = (raw * ax + tx) * inverse
            y = (raw * ay + ty) * inverse
        if color.distorted:
            xd, yd = distort(x.astype(np.float64), y.astype(np.float64), color)
            x = (xd * color.fx).astype(np.float32)
            y = (yd * color.fy).astype(np.float32)
        with np.errstate(invalid="ignore"):  # rays parallel to the image plane: inf
            u = np.rint(x + np.float32(color.cx)).astype(np.int32)
            v = np.rint(y + np.float32(color.cy)).astype(np.int32)
        # Negative coordinates wrap to huge unsigned ones, so one comparison bounds each axis.
        valid = (raw > 0) & (zc > 1e-6)
        valid &= (u.view(np.uint32) < color.width) & (v.view(np.uint32) < color.height)
        idx = np.where(valid, v * color.width + u, self._trash).astype(np.intp)
        out = np.full(self._trash + 1, np.inf, dtype=np.float32)
        scatter_min(out, idx, zc, trash=self._trash)
        image = out[:-1].reshape(color.height, color.width)
        nearest_around = cv2.erode(image, self._fill_kernel, borderType=cv2.BORDER_REPLICATE)
        # OpenCV's masked copies are several times faster than numpy's where= forms.
        # OpenCV takes a scalar for either operand; its stubs know only arrays.
        unfilled = cv2.compare(image, np.inf, cv2.CMP_EQ)  # type: ignore[call-overload]
        cv2.copyTo(nearest_around, unfilled, image)
        still_unfilled = cv2.compare(image, np.inf, cv2.CMP_EQ)  # type: ignore[call-overload]
        cv2.copyTo(self._nan, still_unfilled, image)
        return image


def scatter_min(
    out: npt.NDArray[np.float32],
    idx: npt.NDArray[np.intp],
    values: npt.NDArray[np.float32],
    *,
    trash: int | None = None,
) -> None:
    """``out[idx] = min(out[idx], values)`` with repeated indices, in place; ``out`` starts
    at +inf. ``trash``: an index of ``out`` that collects discarded values, left undefined.

    A plain fancy assignment keeps one writer per pixel; only the writers nearer than the
    one kept need the slower unbuffered ``np.minimum.at``.
    """
    out[idx] = values
    if trash is not None:
        out[trash] = -np.inf
    nearer = values < out[idx]
    if nearer.any():
        np.minimum.at(out, idx[nearer], values[nearer])
