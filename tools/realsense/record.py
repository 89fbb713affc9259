"""Record a tiny known scene with librealsense's own recorder (fixture maker).

Runs under any pyrealsense2: SDK <= 2.54 writes a ROS1 ``.bag``, 2.55+ a ROS2 ``.db3``.
A ``software_device`` with a Depth sensor (z16) and a Color sensor (rgb8) streams a few
frames of known pixels; the expected values (what the scene was built from, and what
librealsense's playback of the file reports) go into ``<output>.npz`` beside it, so tests
can compare every pixel, intrinsic and extrinsic exactly.

    python tools/realsense/record.py tests/fixtures/librealsense/rs259.db3
"""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pyrealsense2 as rs

sys.path.insert(0, str(Path(__file__).resolve().parent))
from playback import play

DEPTH_SIZE = (48, 36)
COLOR_SIZE = (64, 48)
FPS = 30
FRAMES = 5
DEPTH_UNITS = 0.000125
#: Milliseconds of the first frame (hardware clock); color lags depth by 2 ms.
T0_MS = 1_700_000_000_000.0
COLOR_LAG_MS = 2.0
#: A 2-degree rotation about a tilted axis and a few-cm baseline (depth -> color, metres).
ANGLE_RAD = np.deg2rad(2.0)
AXIS = np.array([0.2, 1.0, -0.3]) / np.linalg.norm([0.2, 1.0, -0.3])
TRANSLATION = (0.0148, -0.0007, 0.0021)


def intrinsics(
    size: tuple[int, int], f: tuple[float, float], c: tuple[float, float], model, coeffs
) -> rs.intrinsics:
    intr = rs.intrinsics()
    intr.width, intr.height = size
    intr.fx, intr.fy = f
    intr.ppx, intr.ppy = c
    intr.model = model
    intr.coeffs = list(coeffs)
    return intr


def rotation_matrix() -> np.ndarray:
    """Rodrigues' formula; rows are the output axes."""
    k = np.array([[0, -AXIS[2], AXIS[1]], [AXIS[2], 0, -AXIS[0]], [-AXIS[1], AXIS[0], 0]])
    return np.eye(3) + np.sin(ANGLE_RAD) * k + (1 - np.cos(ANGLE_RAD)) * k @ k


def depth_pixels(i: int) -> np.ndarray:
    """(H, W) uint16 ramps plus a per-frame offset; a zero (invalid) border row and column."""
    w, h = DEPTH_SIZE
    v, u = np.mgrid[0:h, 0:w]
    depth = (4000 + 37 * u + 101 * v + 977 * i).astype(np.uint16)
    depth[0, :] = 0
    depth[:, -1] = 0
    return depth


def color_pixels(i: int) -> np.ndarray:
    """(H, W, 3) uint8 RGB with every channel different and changing with the frame."""
    w, h = COLOR_SIZE
    v, u = np.mgrid[0:h, 0:w]
    return np.stack(
        [(u * 4 + i * 9) % 256, (v * 5 + i * 13) % 256, (u * 3 + v * 2 + i * 41) % 256], axis=-1
    ).astype(np.uint8)


def video_stream(kind, fmt, uid: int, bpp: int, intr: rs.intrinsics) -> rs.video_stream:
    stream = rs.video_stream()
    stream.type, stream.index, stream.uid = kind, 0, uid
    stream.width, stream.height, stream.fps = intr.width, intr.height, FPS
    stream.bpp, stream.fmt, stream.intrinsics = bpp, fmt, intr
    return stream


def record(path: Path) -> dict[str, np.ndarray]:
    """Write ``path`` with librealsense's recorder; returns the values it was built from."""
    depth_intr = intrinsics(
        DEPTH_SIZE, (42.5625, 42.8125), (23.3125, 17.6875), rs.distortion.none, [0.0] * 5
    )
    color_intr = intrinsics(
        COLOR_SIZE,
        (51.71, 51.93),
        (31.86, 24.07),
        rs.distortion.inverse_brown_conrady,
        [0.031, -0.072, 0.0013, -0.0009, 0.011],
    )
    device = rs.software_device()
    device.register_info(rs.camera_info.name, "lightest fixture camera")
    device.register_info(rs.camera_info.serial_number, "000000000001")
    depth_sensor = device.add_sensor("Stereo Module")
    color_sensor = device.add_sensor("RGB Camera")
    depth_profile = depth_sensor.add_video_stream(
        video_stream(rs.stream.depth, rs.format.z16, 0, 2, depth_intr)
    ).as_video_stream_profile()
    color_profile = color_sensor.add_video_stream(
        video_stream(rs.stream.color, rs.format.rgb8, 1, 3, color_intr)
    ).as_video_stream_profile()
    depth_sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNITS)
    extrinsics = rs.extrinsics()
    rotation = rotation_matrix()
    # librealsense stores the rotation column-major.
    extrinsics.rotation = [float(x) for x in rotation.T.ravel()]
    extrinsics.translation = list(TRANSLATION)
    depth_profile.register_extrinsics_to(color_profile, extrinsics)
    device.create_matcher(rs.matchers.default)

    recorder = rs.recorder(str(path), device)
    sync = rs.syncer()
    for sensor, profile in ((depth_sensor, depth_profile), (color_sensor, color_profile)):
        sensor.open(profile)
        sensor.start(sync)
    depth_stamps, color_stamps = [], []
    depth_frames, color_frames = [], []
    for i in range(FRAMES):
        t = T0_MS + i * 1000.0 / FPS
        for sensor, profile, pixels, stamp, bpp, stamps, frames in (
            (depth_sensor, depth_profile, depth_pixels(i), t, 2, depth_stamps, depth_frames),
            (
                color_sensor,
                color_profile,
                color_pixels(i),
                t + COLOR_LAG_MS,
                3,
                color_stamps,
                color_frames,
            ),
        ):
            frame = rs.software_video_frame()
            frame.pixels = np.ascontiguousarray(pixels)
            frame.bpp = bpp
            frame.stride = pixels.shape[1] * bpp
            frame.timestamp = stamp
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.frame_number = i + 1
            frame.profile = profile
            sensor.on_video_frame(frame)
            stamps.append(stamp / 1000.0)
            frames.append(pixels)
    for sensor in (depth_sensor, color_sensor):
        sensor.stop()
        sensor.close()
    recorder.pause()
    del recorder
    return {
        "depth": np.stack(depth_frames),
        "color": np.stack(color_frames),
        "depth_timestamps": np.array(depth_stamps),
        "color_timestamps": np.array(color_stamps),
        "built_rotation": rotation,
        "built_translation": np.array(TRANSLATION),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, help=".bag (SDK <= 2.54) or .db3 (SDK 2.55+)")
    args = parser.parse_args()
    args.output.unlink(missing_ok=True)
    built = record(args.output)
    played = play(args.output)
    # What librealsense plays back must be what it was given: keep one copy of each.
    for key in ("depth", "color", "depth_timestamps", "color_timestamps"):
        if not np.array_equal(played.pop(key), built[key]):
            raise SystemExit(f"{args.output}: librealsense plays back other {key} than recorded")
    np.savez_compressed(
        args.output.with_suffix(".npz"),
        sdk=np.array(version("pyrealsense2")),
        depth_units=np.array(DEPTH_UNITS),
        **built,
        **{f"played_{key}": value for key, value in played.items()},
    )
    print(
        f"wrote {args.output} ({args.output.stat().st_size} bytes), SDK {version('pyrealsense2')}"
    )


if __name__ == "__main__":
    main()
