"""``lightest render RECORDING --objects scene.json --out DIR``: virtual objects composited
into every processed frame with the shadows the estimated lights give them."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from lightest.cli.options import (
    CREATED,
    MANIFESTED,
    OutputFolder,
    add_exposure_argument,
    add_recording_arguments,
    open_replay_of,
    writable_folder,
)
from lightest.composite import Compositor, Lighting, load_scene
from lightest.pipeline import EstimatorConfig, LightEstimator
from lightest.ratio import save_png

if TYPE_CHECKING:
    import argparse


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "render",
        help="composite virtual objects with estimated shadows into the frames, as PNGs",
        description=(
            "Estimate the lights of every frame (as lightest estimate) and render the objects "
            "of --objects (scene.json: shapes standing on the main plane) lit by them, with "
            "their shadows on the real plane by differential rendering, into "
            "DIR/composite_NNNNN.png (NNNNN the 0-based color frame index). Reference frames "
            "are skipped. "
            + MANIFESTED
            + ". The output paths are checked before any work; "
            + CREATED
            + "."
        ),
    )
    add_recording_arguments(parser)
    parser.add_argument("--objects", metavar="JSON", required=True, type=Path, help="scene.json")
    parser.add_argument(
        "--out", metavar="DIR", required=True, type=Path, help="output folder (" + CREATED + ")"
    )
    add_exposure_argument(parser)
    parser.add_argument(
        "--cache", metavar="DIR", type=Path, help="shadow-map cache folder (" + CREATED + ")"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    writable_folder(args.out, "--out")
    writable_folder(args.cache, "--cache")
    objects = load_scene(args.objects)
    with open_replay_of(args) as replay:
        intrinsics = replay.recording.color_intrinsics
        written = 0
        with (
            LightEstimator(
                replay.scene, intrinsics, config=EstimatorConfig(cache_dir=args.cache)
            ) as estimator,
            Compositor(
                intrinsics, replay.scene.geometry.plane.frame, objects, exposure=args.exposure
            ) as compositor,
            OutputFolder(args.out, args.command_line) as out,
        ):
            frames = tqdm(
                replay.frames(),
                total=len(replay),
                desc="lightest render",
                unit="frame",
                disable=args.quiet,
            )
            for frame in frames:
                lighting = Lighting.from_estimate(estimator.estimate(frame))
                composite = compositor.render(frame.color, lighting)
                save_png(out.file(f"composite_{frame.index:05d}.png"), composite.image)
                written += 1
    print(f"wrote {written} composites to {args.out}")
    return 0
