"""``lightest info RECORDING``: what a recording holds, without reading its frames."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

from lightest.recordings import open_recording

if TYPE_CHECKING:
    import argparse

    from lightest.recordings import Recording


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "info",
        help="print the format, streams, calibration and length of a recording",
        description=(
            "Print a recording's format, streams, resolutions, intrinsics, depth-to-color "
            "extrinsics, depth units, frame count, duration and frame rate."
        ),
    )
    parser.add_argument("recording", help="recording file or folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--color-topic", help="color image topic (generic ROS bags)")
    parser.add_argument("--depth-topic", help="depth image topic (generic ROS bags)")
    parser.set_defaults(run=run)


def describe(recording: Recording) -> dict[str, Any]:
    """The ``--json`` object."""
    meta = recording.metadata
    return {
        "path": str(recording.path),
        "format": recording.format,
        "frames": len(recording),
        "fps": recording.fps,
        "duration_s": recording.duration_s,
        "color": _camera(recording.color_intrinsics),
        "depth": _camera(recording.depth_intrinsics),
        "depth_units": recording.info.depth_units,
        "depth_to_color": recording.depth_to_color.to_dict(),
        "depth_frames": recording.info.depth.count,
        "streams": {
            "color": {
                "name": meta["color_stream"],
                "encoding": meta["color_encoding"],
                "topic": meta["color_topic"],
            },
            "depth": {
                "name": meta["depth_stream"],
                "encoding": meta["depth_encoding"],
                "topic": meta["depth_topic"],
            },
        },
        "depth_registered": meta["depth_registered"],
        "device": meta["device"],
    }


def _camera(intrinsics: Any) -> dict[str, Any]:
    d = intrinsics.to_dict()
    return {k: d[k] for k in ("width", "height", "fx", "fy", "cx", "cy", "distortion")}


def run(args: argparse.Namespace) -> int:
    with open_recording(
        args.recording, color_topic=args.color_topic, depth_topic=args.depth_topic
    ) as recording:
        info = describe(recording)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(_text(info))
    return 0


def _text(info: dict[str, Any]) -> str:
    lines = [
        f"recording   {info['path']}",
        f"format      {info['format']}",
        f"frames      {info['frames']} color, {info['depth_frames']} depth",
        f"fps         {info['fps']:.3f}",
        f"duration    {info['duration_s']:.3f} s",
        f"depth units {info['depth_units']:.6g} m",
    ]
    for name in ("color", "depth"):
        cam, stream = info[name], info["streams"][name]
        dist = cam["distortion"]
        lines.append(
            f"{name:<11} {cam['width']}x{cam['height']} {stream['encoding']} "
            f"fx={cam['fx']:.3f} fy={cam['fy']:.3f} cx={cam['cx']:.3f} cy={cam['cy']:.3f} "
            f"{dist['model']} {dist['coeffs']}"
            + (f" topic {stream['topic']}" if stream["topic"] else "")
        )
    ext = info["depth_to_color"]
    lines.append("depth->color rotation " + json.dumps(ext["rotation"]))
    lines.append("depth->color translation " + json.dumps(ext["translation"]) + " m")
    if info["device"]:
        lines.append("device      " + json.dumps(info["device"]))
    return "\n".join(lines)
