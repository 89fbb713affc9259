"""Dump what librealsense's own playback reads from a recording (any SDK version).

Intrinsics, depth-to-color extrinsics, depth units and every depth (z16) and color (rgb8)
frame with its timestamp go into an ``.npz``; the tests run this under pyrealsense2 2.54
(``.bag``) and 2.59 (``.db3``) to prove librealsense plays back what our writers wrote.

    python tools/realsense/playback.py recording.db3 out.npz
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

import numpy as np
import pyrealsense2 as rs

#: Seconds without a new frame after which playback is taken as finished.
IDLE_S = 2.0


def _intrinsics(profile: rs.video_stream_profile) -> dict[str, np.ndarray]:
    intr = profile.get_intrinsics()
    return {
        "size": np.array([intr.width, intr.height]),
        "k": np.array([intr.fx, intr.fy, intr.ppx, intr.ppy]),
        "model": np.array(str(intr.model).split(".")[-1]),
        "coeffs": np.array(intr.coeffs, dtype=np.float64),
    }


def play(path: Path) -> dict[str, np.ndarray]:
    """Everything librealsense reports about ``path``, read without real-time pacing."""
    device = rs.context().load_device(str(path))
    playback = device.as_playback()
    playback.set_real_time(False)
    profiles: dict[str, rs.video_stream_profile] = {}
    sensors = []
    for sensor in device.query_sensors():
        wanted = [
            p.as_video_stream_profile()
            for p in sensor.get_stream_profiles()
            if p.stream_type() in (rs.stream.depth, rs.stream.color) and p.is_video_stream_profile()
        ]
        if wanted:
            sensors.append((sensor, wanted))
            for profile in wanted:
                profiles[str(profile.stream_type()).split(".")[-1]] = profile
    if set(profiles) != {"depth", "color"}:
        raise SystemExit(f"{path}: playback has streams {sorted(profiles)}, not depth and color")
    frames: dict[str, list[tuple[float, np.ndarray]]] = {"depth": [], "color": []}
    last = [time.monotonic()]
    lock = threading.Lock()

    def on_frame(frame: rs.frame) -> None:
        name = str(frame.get_profile().stream_type()).split(".")[-1]
        pixels = np.asanyarray(frame.get_data()).copy()
        with lock:
            frames[name].append((frame.get_timestamp() / 1000.0, pixels))
            last[0] = time.monotonic()

    # Playback starts with the first sensor: hold it until every sensor listens.
    playback.pause()
    for sensor, wanted in sensors:
        sensor.open(wanted)
        sensor.start(on_frame)
    playback.resume()
    # The status reads "stopped" until the reader thread starts: wait for frames to stop.
    last[0] = time.monotonic()
    while time.monotonic() - last[0] < IDLE_S:
        if frames["depth"] and playback.current_status() == rs.playback_status.stopped:
            break
        time.sleep(0.01)
    for sensor, _ in sensors:
        sensor.stop()
        sensor.close()
    depth_sensor = device.first_depth_sensor()
    out: dict[str, np.ndarray] = {
        "depth_units": np.array(depth_sensor.get_depth_scale()),
    }
    extrinsics = profiles["depth"].get_extrinsics_to(profiles["color"])
    out["rotation"] = np.array(extrinsics.rotation, dtype=np.float64).reshape(3, 3).T
    out["translation"] = np.array(extrinsics.translation, dtype=np.float64)
    for name, profile in profiles.items():
        for key, value in _intrinsics(profile).items():
            out[f"{name}_{key}"] = value
        out[f"{name}_fps"] = np.array(profile.fps())
        stamped = sorted(frames[name], key=lambda item: item[0])
        out[f"{name}_timestamps"] = np.array([t for t, _ in stamped])
        out[name] = np.stack([pixels for _, pixels in stamped]) if stamped else np.zeros(0)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("output", type=Path, help=".npz to write")
    args = parser.parse_args()
    np.savez_compressed(args.output, **play(args.recording))


if __name__ == "__main__":
    main()
