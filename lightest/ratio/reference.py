"""The near-ambient reference image of Jiddi et al.: the mean of shadowless frames.

It comes from a frame range of the recording itself, from another recording of the same
view, or from an image file; a synthetic recording states its range in ``truth.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lightest.recordings import RecordingError

if TYPE_CHECKING:
    from collections.abc import Iterable

    import numpy.typing as npt

    from lightest.interfaces import RGBDFrame

#: Suffixes read as a reference image rather than a recording.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm")
TRUTH_NAME = "truth.json"


def mean_color(frames: Iterable[RGBDFrame]) -> tuple[npt.NDArray[np.float32], int]:
    """Mean (H, W, 3) float32 sRGB in [0, 255] of the frames' colors, and how many there were.

    Accumulates in float64: memory stays one image whatever the number of frames.
    """
    total: npt.NDArray[np.float64] | None = None
    count = 0
    for frame in frames:
        if total is None:
            total = np.zeros(frame.color.shape, dtype=np.float64)
        elif frame.color.shape != total.shape:
            msg = f"frame {frame.index} is {frame.color.shape}, earlier frames {total.shape}"
            raise ValueError(msg)
        total += frame.color
        count += 1
    if total is None:
        msg = "no frames to average"
        raise ValueError(msg)
    return (total / count).astype(np.float32), count


def load_reference_image(path: str | Path) -> npt.NDArray[np.float32]:
    """(H, W, 3) float32 sRGB in [0, 255] of an 8- or 16-bit image file (read-only)."""
    path = Path(path)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED | cv2.IMREAD_ANYDEPTH)
    if image is None:
        raise RecordingError(path, "cannot be read as an image")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    scale = 255.0 / 65535.0 if image.dtype == np.uint16 else 1.0
    return (cv2.cvtColor(image, cv2.COLOR_BGR2RGB).astype(np.float32) * scale).astype(np.float32)


def find_reference_frames(recording: str | Path) -> tuple[int, int] | None:
    """``(start, stop)`` from a ``truth.json`` next to (or inside) a recording, else None."""
    recording = Path(recording)
    candidates = [recording.parent / TRUTH_NAME]
    if recording.is_dir():
        candidates.insert(0, recording / TRUTH_NAME)
    for truth in candidates:
        if truth.is_file():
            return _reference_range(truth)
    return None


def _reference_range(truth: Path) -> tuple[int, int] | None:
    try:
        data = json.loads(truth.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RecordingError(truth, f"unreadable truth file ({err})") from err
    value = data.get("reference_frames") if isinstance(data, dict) else None
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int) and v >= 0 for v in value)
        or value[0] >= value[1]
    ):
        raise RecordingError(truth, f"reference_frames must be [start, stop), got {value!r}")
    return value[0], value[1]
