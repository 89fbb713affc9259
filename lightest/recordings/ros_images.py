"""Decoding of ROS image messages shared by every bag reader (ROS1 and ROS2, any layout)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from lightest.interfaces import Intrinsics
from lightest.recordings.codecs import ImageDecodeError, check_size, decode_image

if TYPE_CHECKING:
    import numpy.typing as npt

_RAW_ENCODINGS: dict[str, tuple[np.dtype[Any], int]] = {
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
    "rgba8": (np.dtype(np.uint8), 4),
    "bgra8": (np.dtype(np.uint8), 4),
    "mono8": (np.dtype(np.uint8), 1),
    "8uc1": (np.dtype(np.uint8), 1),
    "8uc3": (np.dtype(np.uint8), 3),
    "mono16": (np.dtype(np.uint16), 1),
    "16uc1": (np.dtype(np.uint16), 1),
    "32fc1": (np.dtype(np.float32), 1),
    # librealsense names its raw formats after rs2_format.
    "z16": (np.dtype(np.uint16), 1),
    "rgb": (np.dtype(np.uint8), 3),
    "bgr": (np.dtype(np.uint8), 3),
}

#: compressedDepth messages start with a ConfigHeader (format enum int32, depth quantization
#: parameters 2 x float32) before the PNG stream.
COMPRESSED_DEPTH_HEADER = 12


def decode_raw(
    encoding: str,
    width: int,
    height: int,
    step: int,
    data: npt.NDArray[np.uint8],
    *,
    big_endian: bool = False,
) -> npt.NDArray[Any]:
    """A sensor_msgs/Image payload as color (H, W, 3) RGB uint8 or depth (H, W)."""
    check_size(width, height)
    key = encoding.strip().lower()
    if key not in _RAW_ENCODINGS:
        msg = f"unsupported image encoding {encoding!r}"
        raise ImageDecodeError(msg)
    dtype, channels = _RAW_ENCODINGS[key]
    row = width * channels * dtype.itemsize
    if step < row or len(data) < step * (height - 1) + row:
        msg = f"{encoding} image of {width}x{height} needs {step * height} bytes, has {len(data)}"
        raise ImageDecodeError(msg)
    buf = np.asarray(data, dtype=np.uint8)
    if step * height <= len(buf):
        rows = buf[: step * height].reshape(height, step)[:, :row]
    else:
        rows = np.stack([buf[i * step : i * step + row] for i in range(height)])
    pixels = np.ascontiguousarray(rows).view(dtype.newbyteorder(">" if big_endian else "<"))
    pixels = pixels.astype(dtype, copy=False)
    image = (
        pixels.reshape(height, width, channels) if channels > 1 else pixels.reshape(height, width)
    )
    return to_rgb(image, key)


def to_rgb(image: npt.NDArray[Any], encoding: str) -> npt.NDArray[Any]:
    """Color images to RGB order; depth passes through."""
    if image.ndim == 2:
        return image
    if encoding.startswith("bgr"):
        image = image[..., 2::-1] if image.shape[2] == 4 else image[..., ::-1]
    elif image.shape[2] == 4:
        image = image[..., :3]
    return np.ascontiguousarray(image)


def decode_compressed(fmt: str, data: npt.NDArray[np.uint8]) -> npt.NDArray[Any]:
    """A sensor_msgs/CompressedImage: PNG/JPEG color (format e.g. ``rgb8; png compressed bgr8``)
    or ``compressedDepth`` (12-byte header, then a 16-bit PNG)."""
    buf = np.asarray(data, dtype=np.uint8)
    lowered = fmt.lower()
    if "compresseddepth" in lowered:
        if len(buf) <= COMPRESSED_DEPTH_HEADER:
            msg = "compressedDepth message shorter than its header"
            raise ImageDecodeError(msg)
        image = decode_image(buf[COMPRESSED_DEPTH_HEADER:], cv2.IMREAD_UNCHANGED)
        if image.ndim != 2:
            msg = f"compressedDepth image has {image.shape[2]} channels, expected 1"
            raise ImageDecodeError(msg)
        return image
    if any(name in lowered for name in ("16uc1", "mono16", "32fc1")):
        return decode_image(buf, cv2.IMREAD_UNCHANGED)
    # OpenCV decodes straight to RGB (one copy fewer than BGR then a swap); the format names
    # the original encoding first and the packed one last ("rgb8; png compressed bgr8").
    return decode_image(buf, cv2.IMREAD_COLOR_RGB)


_DISTORTION_NAMES = {
    "": "none",
    "none": "none",
    "plumb_bob": "brown_conrady",
    "rational_polynomial": "brown_conrady",
    "brown_conrady": "brown_conrady",
    "modified_brown_conrady": "modified_brown_conrady",
    "inverse_brown_conrady": "inverse_brown_conrady",
    "equidistant": "kannala_brandt4",
    "kannala_brandt4": "kannala_brandt4",
    "fisheye": "kannala_brandt4",
}


def intrinsics_from_camera_info(
    width: int, height: int, k: Any, distortion_model: str, d: Any
) -> Intrinsics:
    """Intrinsics from the fields of a sensor_msgs/CameraInfo (K row-major 3x3)."""
    check_size(int(width), int(height))
    k = np.asarray(k, dtype=np.float64).ravel()
    if k.size != 9 or k[0] <= 0 or k[4] <= 0:
        msg = f"camera_info has no valid camera matrix (K={k.tolist()})"
        raise ImageDecodeError(msg)
    name = distortion_model.strip().lower().replace(" ", "_")
    model = _DISTORTION_NAMES.get(name)
    if model is None:
        msg = f"unsupported distortion model {distortion_model!r}"
        raise ImageDecodeError(msg)
    coeffs = [float(c) for c in np.asarray(d, dtype=np.float64).ravel()[:5]]
    coeffs += [0.0] * (5 - len(coeffs))
    return Intrinsics(
        width=int(width),
        height=int(height),
        fx=float(k[0]),
        fy=float(k[4]),
        cx=float(k[2]),
        cy=float(k[5]),
        model=model,
        coeffs=tuple(coeffs),  # type: ignore[arg-type]
    )


def image_size(image: Any) -> str:
    """``WxH`` of an image (or anything with its ``shape``), for messages."""
    return "x".join(str(n) for n in image.shape[1::-1])
