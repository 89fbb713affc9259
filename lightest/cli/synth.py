"""``lightest synth --out DIR``: a synthetic R200-like recording with its exact ground truth."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lightest.cli import UsageError
from lightest.cli.options import CREATED, finite_number, writable_folder
from lightest.recordings import RECORDING_NAMES, WRITE_FORMATS
from lightest.synth import PRESETS, generate_scene, write_synth

if TYPE_CHECKING:
    from lightest.synth import SceneConfig

#: The --scale range: frames of 6x5 to 2560x1920 pixels (below it the layout finds no room
#: for the occluders, above it the frames take the memory).
SCALES = (0.01, 4.0)
_SEGMENT_OPTIONS = ("reference", "static", "move", "switch", "dim")
#: The options that set the SceneConfig fields its errors name, where the option's own type
#: does not check the range.
_FIELD_OPTIONS = {"lights": "--lights", "occluders": "--occluders"}


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "synth",
        help="generate a synthetic RGB-D recording with ground-truth lights and shadows",
        description=(
            "Render a seeded synthetic scene as an Intel RealSense R200 would record it: a "
            "textured table seen obliquely, occluders standing on it, 1-3 point lights (or "
            "lamps with a size: --light-radius) above it, auto-exposed noisy sRGB color "
            "(640x480) and R200-like depth (480x360, its own camera, holes, flying pixels, "
            "z^2 noise). The frames are a shadowless reference segment, a static segment, "
            "then one light moves, one switches off and on, one dims. DIR receives the "
            "recording, truth.json (calibration, plane, occluders, per frame lights and "
            "exposure) and masks.npz (plane, occluder, shadow, visibility)."
        ),
        epilog="presets: " + "; ".join(f"{k}: {_describe(c)}" for k, c in PRESETS.items()),
    )
    parser.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        type=Path,
        help="output folder, checked before any work (" + CREATED + ")",
    )
    parser.add_argument(
        "--format",
        choices=WRITE_FORMATS,
        default="db3",
        help="recording format: "
        + ", ".join(f"{k} ({v})" for k, v in RECORDING_NAMES.items())
        + " (default: db3)",
    )
    parser.add_argument(
        "--color-codec",
        choices=("png", "jpeg"),
        default="png",
        help="color compression of the db3 format (default: png, lossless; jpeg is ~10x smaller)",
    )
    parser.add_argument("--seed", type=_count, default=0, help="scene seed (default: 0)")
    parser.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="default",
        help="starting configuration (default: default)",
    )
    for name in _SEGMENT_OPTIONS:
        parser.add_argument(
            f"--{name}-frames", type=_count, metavar="N", help=f"frames of the {name} segment"
        )
    parser.add_argument("--lights", type=int, metavar="N", help="lights (1-8)")
    parser.add_argument("--occluders", type=_count, metavar="N", help="occluders (0-8)")
    parser.add_argument(
        "--light-radius",
        type=finite_number(0),
        metavar="M",
        help="every light a spherical lamp of radius M metres, casting soft shadows "
        "(default 0: point lights; the soft preset draws 0-0.03 per light)",
    )
    parser.add_argument(
        "--exposure-jitter",
        type=finite_number(0),
        metavar="X",
        help="auto-exposure wander: gain within exp(+-X) (0: fixed exposure; default 0.25)",
    )
    color = parser.add_mutually_exclusive_group()
    color.add_argument(
        "--tint",
        dest="tint",
        action="store_true",
        default=None,
        help="lights with color temperatures of 2700-6500 K (default)",
    )
    color.add_argument("--white", dest="tint", action="store_false", help="white lights")
    parser.add_argument(
        "--scale",
        type=finite_number(*SCALES),
        metavar="F",
        help=f"shrink both cameras by F (e.g. 0.5 for tests; {SCALES[0]:g}-{SCALES[1]:g})",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--outdoor",
        action="store_true",
        help="a day's timelapse under the real sun path instead (lightest.synth.outdoor; "
        "takes --seed, --scale, --format; writes outdoor.json too)",
    )
    parser.set_defaults(run=run)


def _describe(config: SceneConfig) -> str:
    lights = "tinted" if config.tint else "white"
    exposure = "auto exposure" if config.exposure_jitter else "fixed exposure"
    return (
        f"{config.frame_count} frames, {config.lights} {lights} lights, "
        f"{config.occluders} occluders, {exposure}"
    ) + (_radii(config.light_radius_m) if config.area_lights else "")


def _radii(radii: tuple[float, float]) -> str:
    lo, hi = (f"{100 * r:g}" for r in radii)
    return f", lamps of radius {lo} cm" if lo == hi else f", lamps of radius {lo}-{hi} cm"


def _count(text: str) -> int:
    value = int(text)
    if value < 0:
        msg = f"{text} is negative"
        raise argparse.ArgumentTypeError(msg)
    return value


def config_from_args(args: argparse.Namespace) -> SceneConfig:
    """The preset with the options given on the command line applied."""
    changes: dict[str, Any] = {
        f"{name}_frames": getattr(args, f"{name}_frames") for name in _SEGMENT_OPTIONS
    }
    changes.update(
        lights=args.lights,
        occluders=args.occluders,
        exposure_jitter=args.exposure_jitter,
        tint=args.tint,
        scale=args.scale,
        light_radius_m=None if args.light_radius is None else (args.light_radius,) * 2,
    )
    try:
        return PRESETS[args.preset].replace(**{k: v for k, v in changes.items() if v is not None})
    except ValueError as err:
        raise UsageError(_in_options(str(err))) from err


def _in_options(message: str) -> str:
    """A SceneConfig error in the words of the options (``lights must be 1-8`` as
    ``--lights must be 1-8``), so that it says which option to change."""
    field, sep, rest = message.partition(" must ")
    if sep and field in _FIELD_OPTIONS:
        return f"{_FIELD_OPTIONS[field]} must {rest}"
    if message == "the recording needs at least one frame":
        return "--reference/static/move/switch/dim-frames: " + message
    return message


def run(args: argparse.Namespace) -> int:
    writable_folder(args.out, "--out")
    if args.outdoor:
        return _run_outdoor(args)
    config = config_from_args(args)
    try:
        scene = generate_scene(config, args.seed)
    except ValueError as err:
        raise UsageError(str(err)) from err
    try:
        path = write_synth(
            args.out,
            scene,
            fmt=args.format,
            color_codec=args.color_codec,
            progress=not args.quiet,
        )
    except ValueError as err:
        raise UsageError(str(err)) from err
    start, stop = scene.reference_frames
    print(f"recording   {path}")
    print(f"truth       {path.parent / 'truth.json'} and masks.npz")
    print(
        f"frames      {len(scene.frames)} (reference {start}-{stop - 1}), "
        f"{len(scene.lights)} lights, {len(scene.occluders)} occluders, seed {args.seed}"
    )
    return 0


def _run_outdoor(args: argparse.Namespace) -> int:
    from lightest.synth import OUTDOOR_PRESET, generate_outdoor, write_outdoor

    config = OUTDOOR_PRESET if args.scale is None else replace(OUTDOOR_PRESET, scale=args.scale)
    outdoor = generate_outdoor(config, args.seed)
    path = write_outdoor(args.out, outdoor, fmt=args.format, progress=not args.quiet)
    print(f"recording   {path}")
    print(f"truth       {path.parent / 'truth.json'}, masks.npz and outdoor.json")
    return 0
