"""PNG and JPEG decoding that turns corrupt data into an error instead of lines on stderr.

cv2.imdecode lets libpng and libjpeg print their complaints to the process's stderr and
still returns an image for most corrupt JPEGs (garbage below the damage). Here:

- PNG: every chunk's CRC is checked (zlib.crc32) before decoding, so damaged or truncated
  data never reaches libpng; exact for any change to the stored bytes.
- JPEG: has no checksum, and its corruption shows only while decoding (the entropy-coded
  data desynchronises), so libjpeg's own warnings are the signal: fd 2 is pointed at a
  file for the decode and what libjpeg wrote there becomes the error. A change that still
  decodes without a warning (a flipped coefficient) cannot be seen by any decoder.
"""

from __future__ import annotations

import os
import re
import tempfile
import threading
import zlib
from contextlib import contextmanager
from functools import cache
from typing import IO, TYPE_CHECKING, Any

import cv2
import numpy as np

if TYPE_CHECKING:
    from collections.abc import Iterator

    import numpy.typing as npt

#: Largest image side accepted: guards against absurd dimensions in corrupt headers.
MAX_SIDE = 8192

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOI = b"\xff\xd8"
#: libjpeg's warnings about damaged data (jerror.h's JWRN_* texts), one per line it prints.
_JPEG_CORRUPTION = re.compile(
    r"^(?:Corrupt JPEG data|Premature end of JPEG file|Invalid SOS parameters|"
    r"Inconsistent progression sequence).*$",
    re.MULTILINE,
)

#: fd 2 is the process's: one JPEG decode at a time redirects it (cv2 releases the GIL).
_STDERR_LOCK = threading.Lock()


class ImageDecodeError(ValueError):
    """An image message that cannot be decoded; the reader adds the file name."""


class CorruptImageError(ImageDecodeError):
    """A PNG or JPEG stream damaged after it was written: a CRC or libjpeg says so."""


def check_size(width: int, height: int) -> None:
    if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        msg = f"absurd image size {width}x{height}"
        raise ImageDecodeError(msg)


def decode_image(buf: npt.NDArray[np.uint8], flags: int) -> npt.NDArray[Any]:
    """A PNG or JPEG stream decoded by cv2 with ``flags``; corrupt data raises
    :class:`ImageDecodeError` and prints nothing."""
    head = bytes(buf[:8])
    if head == _PNG_SIGNATURE:
        _check_png(np.ascontiguousarray(buf).data)
        image = _imdecode(buf, flags)
    elif head.startswith(_JPEG_SOI):
        image = _imdecode_jpeg(buf, flags)
    else:
        image = _imdecode(buf, flags)
    check_size(image.shape[1], image.shape[0])
    return image


def _check_png(data: memoryview) -> None:
    """Chunk lengths within the stream, every CRC right, and IEND reached."""
    offset = len(_PNG_SIGNATURE)
    while offset + 12 <= len(data):
        length = int.from_bytes(data[offset : offset + 4], "big")
        end = offset + 8 + length
        if end + 4 > len(data):
            break
        kind = bytes(data[offset + 4 : offset + 8])
        if zlib.crc32(data[offset + 4 : end]) != int.from_bytes(data[end : end + 4], "big"):
            name = kind.decode("latin-1")
            msg = f"corrupt PNG data (CRC error in the {name!r} chunk at byte {offset})"
            raise CorruptImageError(msg)
        if kind == b"IEND":
            return
        offset = end + 4
    msg = f"corrupt PNG data (truncated at byte {len(data)}: no IEND chunk)"
    raise CorruptImageError(msg)


def _imdecode_jpeg(buf: npt.NDArray[np.uint8], flags: int) -> npt.NDArray[Any]:
    warnings: list[str] = []
    with _libjpeg_warnings(warnings):
        image = _imdecode(buf, flags)
    if warnings:
        msg = f"corrupt JPEG data (libjpeg: {'; '.join(dict.fromkeys(warnings))})"
        raise CorruptImageError(msg)
    return image


@contextmanager
def _libjpeg_warnings(warnings: list[str]) -> Iterator[None]:
    """fd 2 goes to a file while the block runs; libjpeg's corruption warnings written there
    are appended to ``warnings``, anything else (another thread's output meanwhile) goes on
    to stderr."""
    with _STDERR_LOCK:
        sink = _sink().fileno()
        os.ftruncate(sink, 0)
        os.lseek(sink, 0, os.SEEK_SET)
        saved = os.dup(2)
        try:
            os.dup2(sink, 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
        finally:
            os.close(saved)
            _sort_lines(os.pread(sink, os.fstat(sink).st_size, 0), warnings)


@cache
def _sink() -> IO[bytes]:
    """One file reused by every decode (under the lock)."""
    return tempfile.TemporaryFile()


def _sort_lines(written: bytes, warnings: list[str]) -> None:
    if not written:
        return
    text = written.decode("utf-8", errors="replace")
    warnings.extend(_JPEG_CORRUPTION.findall(text))
    others = _JPEG_CORRUPTION.sub("", text).strip("\n")
    if others:
        os.write(2, others.encode() + b"\n")


def _imdecode(buf: npt.NDArray[np.uint8], flags: int) -> npt.NDArray[Any]:
    try:
        image = cv2.imdecode(buf, flags)
    except cv2.error as err:
        msg = f"compressed image does not decode ({err.msg.strip()})"
        raise ImageDecodeError(msg) from err
    if image is None:
        msg = "compressed image does not decode"
        raise ImageDecodeError(msg)
    return image
