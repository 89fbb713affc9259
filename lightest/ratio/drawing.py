"""Pictures of ratio maps in the style of Jiddi et al.'s Fig. 2 (column 2), and atomic saves."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lightest.atomic import write_atomic

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.ratio.estimator import RatioMap

#: RGB colors of the picture's classes.
BACKGROUND_RGB = (255, 0, 0)
OCCLUDER_RGB = (0, 0, 255)
UNMATCHED_RGB = (0, 255, 0)


def ratio_image(ratio_map: RatioMap) -> npt.NDArray[np.uint8]:
    """(H, W, 3) uint8 RGB: background red, occluders blue, plane ratio as grey (lit white),
    unmatched plane pixels green."""
    out = np.zeros((*ratio_map.delta.shape, 3), dtype=np.uint8)
    out[ratio_map.background] = BACKGROUND_RGB
    out[ratio_map.occluders] = OCCLUDER_RGB
    grey = np.rint(255 * np.clip(np.nan_to_num(ratio_map.delta), 0.0, 1.0)).astype(np.uint8)
    on_plane = ratio_map.plane & ~ratio_map.unmatched
    out[on_plane] = grey[on_plane, None]
    out[ratio_map.unmatched] = UNMATCHED_RGB
    return out


def save_png(path: str | Path, rgb: npt.NDArray[np.uint8]) -> None:
    """Write (H, W, 3) uint8 RGB, or (H, W) uint8 grey, as PNG atomically."""
    ok, encoded = cv2.imencode(
        ".png", rgb if rgb.ndim == 2 else cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    )
    if not ok:
        msg = f"PNG encoding failed for {path}"
        raise OSError(msg)
    write_atomic(Path(path), lambda stream: stream.write(encoded.tobytes()))


def save_npy(path: str | Path, array: npt.NDArray[np.generic]) -> None:
    """Write ``array`` as .npy atomically."""
    write_atomic(Path(path), lambda stream: np.save(stream, array))
