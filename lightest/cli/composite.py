"""``lightest composite --stream NAME --objects scene.json --out DIR``: the live compositor."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lightest.cli.options import (
    CREATED,
    add_client_arguments,
    add_exposure_argument,
    stream_name,
    writable_folder,
)
from lightest.composite import load_scene

if TYPE_CHECKING:
    import argparse


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "composite",
        help="render virtual objects into a live lightest serve stream (zenoh)",
        description=(
            "Subscribe to lightest/<stream>/{camera,plane,lights,frame} (camera and plane also "
            "by query, for a late join), render the objects of --objects lit by each frame's "
            "lights with their shadows on the real plane, write DIR/composite_NNNNN.png and "
            "publish lightest/<stream>/composite (JPEG). Every message is checked against its "
            "JSON Schema; one that fails is dropped, with a warning per kind every few seconds. "
            "By default a zenoh peer listening on loopback only, without multicast scouting; "
            "--config FILE for another (the secure profile: lightest certs). Runs until "
            "SIGINT/SIGTERM."
        ),
    )
    parser.add_argument(
        "--stream", type=stream_name, default="default", help="stream name (default: default)"
    )
    parser.add_argument("--objects", metavar="JSON", required=True, type=Path, help="scene.json")
    parser.add_argument(
        "--out", metavar="DIR", required=True, type=Path, help="output folder (" + CREATED + ")"
    )
    add_client_arguments(parser, config_example="compositor.json5")
    add_exposure_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import zenoh

    from lightest.cli import UsageError
    from lightest.service import run_compositor

    writable_folder(args.out, "--out")
    objects = load_scene(args.objects)
    try:
        written = run_compositor(
            args.stream,
            objects,
            args.out,
            config=args.config,
            connect=args.connect,
            exposure=args.exposure,
        )
    except zenoh.ZError as err:
        raise UsageError(f"zenoh: {err}") from err
    print(f"wrote {written} composites to {args.out}")
    return 0
