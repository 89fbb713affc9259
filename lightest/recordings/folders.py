"""Image-folder recordings: TUM RGB-D and Open3D/Redwood, depth already registered to color.

TUM RGB-D: ``rgb/`` and ``depth/`` PNGs listed with their timestamps in ``rgb.txt`` and
``depth.txt``; depth 16-bit at 5000 units per metre. Open3D/Redwood: ``color/`` (JPEG or PNG)
and ``depth/`` (16-bit PNG, millimetres) paired by sorted name. Calibration is Open3D's
PinholeCameraIntrinsic JSON where the folder has one.
"""

from __future__ import annotations

import json
import logging
import re
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import cv2
import numpy as np

from lightest.atomic import atomic_path
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.recordings.codecs import CorruptImageError, ImageDecodeError, decode_image
from lightest.recordings.errors import RecordingError
from lightest.recordings.registration import DepthRegistration
from lightest.recordings.source import SourceInfo, StampedImage, StreamInfo

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence
    from pathlib import Path

    import numpy.typing as npt

    from lightest.recordings.source import RecordingContent

log = logging.getLogger(__name__)

LAYOUTS = ("tum", "redwood")
#: Metres per raw depth unit of each layout.
DEPTH_UNITS = {"tum": 1 / 5000, "redwood": 0.001}
#: Calibration files looked for, first found wins; the first is the one the writer writes.
INTRINSICS_FILES = {
    "tum": ("intrinsics.json", "camera.json"),
    "redwood": ("camera_intrinsic.json", "intrinsic.json"),
}
#: The ROS openni default TUM documents for its 640x480 images (Open3D's PrimeSenseDefault).
DEFAULT_INTRINSICS = Intrinsics(width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5)
#: Redwood folders state no times: frames are ``index / REDWOOD_FPS`` unless this file exists.
REDWOOD_FPS = 30.0
TIMESTAMPS_FILE = "timestamps.txt"
COLOR_SUFFIXES = (".png", ".jpg", ".jpeg")


class _Frame(NamedTuple):
    timestamp: float
    file: Path


def open_folder(path: Path, *, layout: str) -> FolderSource:
    """A TUM RGB-D (``layout="tum"``) or Open3D/Redwood (``"redwood"``) folder, read-only."""
    if layout not in LAYOUTS:
        msg = f"unknown folder layout {layout!r} (choose from {', '.join(LAYOUTS)})"
        raise ValueError(msg)
    if layout == "tum":
        color = _tum_list(path / "rgb.txt")
        depth = _tum_list(path / "depth.txt")
        fps = measured_fps([frame.timestamp for frame in color])
    else:
        color_files = _sorted_images(path / "color", COLOR_SUFFIXES)
        depth_files = _sorted_images(path / "depth", (".png",))
        if len(color_files) != len(depth_files):
            problem = f"color/ has {len(color_files)} images but depth/ has {len(depth_files)}"
            raise RecordingError(path, problem)
        stamps = _redwood_stamps(path, len(color_files))
        color = [_Frame(t, f) for t, f in zip(stamps, color_files, strict=True)]
        depth = [_Frame(t, f) for t, f in zip(stamps, depth_files, strict=True)]
        fps = measured_fps(stamps) if (path / TIMESTAMPS_FILE).is_file() else REDWOOD_FPS
    first_color = read_color(color[0].file)
    first_depth = read_depth(depth[0].file)
    height, width = first_color.shape[:2]
    if first_depth.shape != (height, width):
        problem = f"depth is {_size(first_depth)} but color is {_size(first_color)}"
        raise RecordingError(depth[0].file, problem)
    intrinsics = _intrinsics(path, layout, width, height)
    info = SourceInfo(
        format=layout,
        color=StreamInfo("color", _encoding(color[0].file), intrinsics, len(color), fps),
        depth=StreamInfo("depth", "16-bit png", intrinsics, len(depth), fps),
        depth_to_color=Extrinsics(),
        depth_units=DEPTH_UNITS[layout],
        depth_registered=True,
    )
    return FolderSource(path, info, color, depth)


class FolderSource:
    """Decodes one image file per frame (cv2), so memory stays one frame per stream; a corrupt
    file raises :class:`RecordingError` naming it."""

    def __init__(
        self, path: Path, info: SourceInfo, color: Sequence[_Frame], depth: Sequence[_Frame]
    ) -> None:
        self.path = path
        self.info = info
        self._color = color
        self._depth = depth

    def color_images(self) -> Iterator[StampedImage]:
        for frame in self._color:
            yield StampedImage(frame.timestamp, self._checked(read_color(frame.file), frame.file))

    def depth_images(self) -> Iterator[StampedImage]:
        for frame in self._depth:
            yield StampedImage(frame.timestamp, self._checked(read_depth(frame.file), frame.file))

    def _checked(self, image: npt.NDArray[Any], file: Path) -> npt.NDArray[Any]:
        intrinsics = self.info.color.intrinsics
        if image.shape[:2] != (intrinsics.height, intrinsics.width):
            problem = f"image is {_size(image)}, the recording's are {_size(intrinsics)}"
            raise RecordingError(file, problem)
        return image

    def close(self) -> None:
        """Nothing is held open between frames."""


def _encoding(file: Path) -> str:
    return "jpeg" if file.suffix.lower() in (".jpg", ".jpeg") else "png"


def read_color(file: Path) -> npt.NDArray[np.uint8]:
    """An 8-bit image file as (H, W, 3) RGB (gray is replicated, alpha dropped)."""
    image = _imread(file)
    if image.dtype != np.uint8:
        raise RecordingError(file, f"color image is {image.dtype}, expected 8-bit")
    if image.ndim == 2:
        code = cv2.COLOR_GRAY2RGB
    else:
        code = cv2.COLOR_BGRA2RGB if image.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return cast("npt.NDArray[np.uint8]", cv2.cvtColor(image, code))


def read_depth(file: Path) -> npt.NDArray[np.uint16]:
    """A 16-bit single-channel PNG, raw units."""
    image = _imread(file)
    if image.dtype != np.uint16 or image.ndim != 2:
        channels = 1 if image.ndim == 2 else image.shape[2]
        problem = f"depth image is {image.dtype} x {channels}, expected 16-bit single channel"
        raise RecordingError(file, problem)
    return image


def _imread(file: Path) -> npt.NDArray[Any]:
    try:
        data = np.fromfile(file, dtype=np.uint8)
    except OSError as err:
        raise RecordingError(file, f"cannot be read ({err.strerror or err})") from err
    try:
        return decode_image(data, cv2.IMREAD_UNCHANGED)
    except ImageDecodeError as err:
        detail = f" ({err})" if isinstance(err, CorruptImageError) else ""
        raise RecordingError(file, f"not a readable PNG or JPEG image{detail}") from err


def _tum_list(listing: Path) -> list[_Frame]:
    """``timestamp filename`` lines (``#`` comments), time-ordered, every file present."""
    try:
        text = listing.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise RecordingError(listing, f"cannot be read ({err})") from err
    frames = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        try:
            timestamp = float(fields[0])
        except ValueError:
            timestamp = float("nan")
        if len(fields) < 2 or not np.isfinite(timestamp):
            raise RecordingError(listing, f"line {number} is not 'timestamp filename': {line!r}")
        file = listing.parent / fields[1]
        if not file.is_file():
            raise RecordingError(listing, f"line {number}: {fields[1]} does not exist")
        frames.append(_Frame(timestamp, file))
    if not frames:
        raise RecordingError(listing, "lists no images")
    return sorted(frames, key=lambda frame: frame.timestamp)


def _sorted_images(folder: Path, suffixes: tuple[str, ...]) -> list[Path]:
    """Image files by natural name order (``2.png`` before ``10.png``)."""
    try:
        files = [f for f in folder.iterdir() if f.suffix.lower() in suffixes and f.is_file()]
    except OSError as err:
        raise RecordingError(folder, f"cannot be listed ({err.strerror or err})") from err
    if not files:
        raise RecordingError(folder, f"has no {'/'.join(suffixes)} images")

    def natural(file: Path) -> list[Any]:
        return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", file.name)]

    return sorted(files, key=natural)


def _redwood_stamps(path: Path, count: int) -> list[float]:
    listing = path / TIMESTAMPS_FILE
    if not listing.is_file():
        return [index / REDWOOD_FPS for index in range(count)]
    try:
        lines = listing.read_text(encoding="utf-8").splitlines()
        stamps = [float(line.split()[0]) for line in lines if line.strip()[:1] not in ("", "#")]
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise RecordingError(listing, f"is not one timestamp per line ({err})") from err
    if len(stamps) != count:
        raise RecordingError(listing, f"has {len(stamps)} timestamps for {count} frames")
    return stamps


def _intrinsics(path: Path, layout: str, width: int, height: int) -> Intrinsics:
    for name in INTRINSICS_FILES[layout]:
        file = path / name
        if file.is_file():
            intrinsics = _read_intrinsics(file)
            if (intrinsics.width, intrinsics.height) != (width, height):
                problem = f"is for {_size(intrinsics)} images, the recording's are {width}x{height}"
                raise RecordingError(file, problem)
            return intrinsics
    if (width, height) != (DEFAULT_INTRINSICS.width, DEFAULT_INTRINSICS.height):
        problem = (
            f"no {' or '.join(INTRINSICS_FILES[layout])} and the images are {width}x{height}, "
            "not the 640x480 the default calibration is for"
        )
        raise RecordingError(path, problem)
    log.warning("%s: no intrinsics file; using the 640x480 default fx=fy=525", path)
    return DEFAULT_INTRINSICS


def _read_intrinsics(file: Path) -> Intrinsics:
    """Open3D's PinholeCameraIntrinsic JSON (``intrinsic_matrix`` column-major), plus our
    optional ``distortion`` ({"model", "coeffs"}), which Open3D ignores."""
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
        k = np.asarray(data["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T
        distortion = data.get("distortion", {"model": "none", "coeffs": [0.0] * 5})
        intrinsics = Intrinsics(
            width=int(data["width"]),
            height=int(data["height"]),
            fx=float(k[0, 0]),
            fy=float(k[1, 1]),
            cx=float(k[0, 2]),
            cy=float(k[1, 2]),
            model=distortion["model"],
            coeffs=tuple(distortion["coeffs"]),
        )
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError) as err:
        raise RecordingError(file, f"is not a PinholeCameraIntrinsic JSON ({err})") from err
    if not (intrinsics.fx > 0 and intrinsics.fy > 0 and intrinsics.width > 0):
        raise RecordingError(file, "has no valid camera matrix")
    return intrinsics


def _intrinsics_json(intrinsics: Intrinsics) -> str:
    k = intrinsics.matrix
    return json.dumps(
        {
            "width": intrinsics.width,
            "height": intrinsics.height,
            "intrinsic_matrix": k.T.ravel().tolist(),
            "distortion": {"model": intrinsics.model, "coeffs": list(intrinsics.coeffs)},
        },
        indent=2,
    )


def _size(thing: Any) -> str:
    if isinstance(thing, Intrinsics):
        return f"{thing.width}x{thing.height}"
    return f"{thing.shape[1]}x{thing.shape[0]}"


def measured_fps(stamps: Sequence[float]) -> float | None:
    """Frame rate from the median step of the timestamps (robust to dropped frames)."""
    steps = np.diff(np.asarray(stamps, dtype=np.float64))
    steps = steps[steps > 0]
    return round(1.0 / float(np.median(steps)), 3) if steps.size else None


def quantize_depth(metres: npt.NDArray[np.floating], units: float) -> npt.NDArray[np.uint16]:
    """Depth in metres as uint16 ``units``; NaN, non-positive and out-of-range become 0."""
    with np.errstate(invalid="ignore"):
        raw = np.rint(metres / units)
        valid = (raw > 0) & (raw <= np.iinfo(np.uint16).max)
    return np.where(valid, raw, 0).astype(np.uint16)


# --- writer -------------------------------------------------------------------------------


def write_folder(path: Path, content: RecordingContent, *, layout: str) -> None:
    """Write ``content`` as a TUM RGB-D or Open3D/Redwood folder, atomically.

    The folder holds registered depth, so depth is first reprojected into the color camera
    and stored at the color resolution in the layout's units; color is lossless PNG.
    """
    if layout not in LAYOUTS:
        msg = f"unknown folder layout {layout!r} (choose from {', '.join(LAYOUTS)})"
        raise ValueError(msg)
    info = content.info
    registration = DepthRegistration(
        info.depth.intrinsics,
        info.color.intrinsics,
        info.depth_to_color,
        depth_units=info.depth_units,
    )
    units = DEPTH_UNITS[layout]
    with atomic_path(path) as tmp:
        (tmp / ("rgb" if layout == "tum" else "color")).mkdir(parents=True)
        (tmp / "depth").mkdir()
        color_lines, depth_lines = [], []
        for index, (color, depth) in enumerate(content.frames):
            if color.image.shape[:2] != (info.color.intrinsics.height, info.color.intrinsics.width):
                msg = f"color image {_size(color.image)} is not {_size(info.color.intrinsics)}"
                raise ValueError(msg)
            registered = quantize_depth(registration(depth.image), units)
            if layout == "tum":
                color_name = f"rgb/{color.timestamp:.6f}.png"
                depth_name = f"depth/{depth.timestamp:.6f}.png"
                color_lines.append(f"{color.timestamp!r} {color_name}")
                depth_lines.append(f"{depth.timestamp!r} {depth_name}")
            else:
                color_name = f"color/{index:06d}.png"
                depth_name = f"depth/{index:06d}.png"
                color_lines.append(repr(color.timestamp))
            _imwrite(tmp / color_name, cv2.cvtColor(color.image, cv2.COLOR_RGB2BGR))
            _imwrite(tmp / depth_name, registered)
        if layout == "tum":
            _write_text(tmp / "rgb.txt", ["# color images", "# timestamp filename", *color_lines])
            _write_text(tmp / "depth.txt", ["# depth images", "# timestamp filename", *depth_lines])
        else:
            _write_text(tmp / TIMESTAMPS_FILE, ["# timestamp (s) of each frame", *color_lines])
        intrinsics_file = tmp / INTRINSICS_FILES[layout][0]
        intrinsics_file.write_text(_intrinsics_json(info.color.intrinsics) + "\n", encoding="utf-8")


def _imwrite(file: Path, image: npt.NDArray[Any]) -> None:
    if file.exists():
        msg = f"two frames share the file name {file.name} (timestamps within 1 µs)"
        raise ValueError(msg)
    if not cv2.imwrite(str(file), image):
        msg = f"cannot write {file}"
        raise OSError(msg)


def _write_text(file: Path, lines: list[str]) -> None:
    file.write_text("\n".join(lines) + "\n", encoding="utf-8")
