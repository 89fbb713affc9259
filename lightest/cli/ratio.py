"""``lightest ratio RECORDING``: the illumination-ratio map of every frame, as .npy and .png."""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from lightest.cli import UsageError
from lightest.cli.options import (
    CREATED,
    MANIFESTED,
    OutputFolder,
    add_recording_arguments,
    finite_number,
    frame_range,
    open_replay_of,
    writable_folder,
)
from lightest.geometry import GeometryError
from lightest.ratio import (
    DEFAULT_MAP_VARIANT,
    MAP_VARIANTS,
    RatioConfig,
    ratio_image,
    ratio_maps,
    save_npy,
    save_png,
)


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "ratio",
        help="write the illumination-ratio map (shadows on the main plane) of each frame",
        description=(
            "Find the main plane once (median depth of the reference frames), then write for "
            "each frame DIR/ratio_NNNNN.npy (float32 ratio per color pixel: 1 lit, <1 shadowed, "
            "NaN off the plane or unmatched) and DIR/ratio_NNNNN.png (background red, "
            "occluders blue, ratio grey, unmatched green); NNNNN is the 0-based frame index. "
            + MANIFESTED
            + ". DIR is checked before any work; "
            + CREATED
            + "."
        ),
    )
    add_recording_arguments(parser)
    parser.add_argument(
        "--out", metavar="DIR", required=True, type=Path, help="output folder (" + CREATED + ")"
    )
    parser.add_argument(
        "--geometry-frames",
        metavar="A:B",
        type=frame_range,
        help="frames whose median depth gives the plane (default: the reference frames, "
        "else the first frames)",
    )
    parser.add_argument(
        "--variant",
        choices=tuple(MAP_VARIANTS),
        default=DEFAULT_MAP_VARIANT,
        help="which ratio the maps hold (default: %(default)s). "
        + "; ".join(f"{name} = {text}" for name, text in MAP_VARIANTS.items()),
    )
    parser.add_argument(
        "--dense", action="store_true", help="fill unmatched pixels (matting Laplacian)"
    )
    parser.add_argument(
        "--eps-r", type=finite_number(0), default=RatioConfig.eps_r, help="CIELAB match"
    )
    parser.add_argument(
        "--eps-l", type=finite_number(0), default=RatioConfig.eps_l, help="L* vote margin"
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    writable_folder(args.out, "--out")
    config = RatioConfig(eps_r=args.eps_r, eps_l=args.eps_l)
    # The reference frames get ratio maps too.
    with open_replay_of(args, estimated=False) as replay:
        scene, recording = replay.scene, replay.recording
        try:
            maps = ratio_maps(scene.geometry, scene.reference, args.variant, config=config)
        except GeometryError as err:
            raise UsageError(f"{recording.path}: {err}") from err
        written = 0
        frames = tqdm(
            # Every frame of the span, the reference frames included.
            recording.frames(*replay.span),
            total=replay.span[1] - replay.span[0],
            desc="lightest ratio",
            unit="frame",
        )
        with OutputFolder(args.out, args.command_line) as out:
            for frame in frames:
                ratio_map = maps(frame.color, dense=args.dense)
                stem = f"ratio_{frame.index:05d}"
                save_npy(out.file(f"{stem}.npy"), ratio_map.delta)
                save_png(out.file(f"{stem}.png"), ratio_image(ratio_map))
                written += 1
    print(f"wrote {written} ratio maps to {args.out}")
    return 0
