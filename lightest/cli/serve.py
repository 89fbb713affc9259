"""``lightest serve RECORDING``: the live light service over zenoh (see docs/topics.md)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lightest.cli.options import (
    CREATED,
    add_budget_argument,
    add_recording_arguments,
    add_rerun_argument,
    check_rerun,
    finite_number,
    stream_name,
    writable_folder,
    zenoh_endpoint,
)
from lightest.pipeline import LIVE_BUDGET

if TYPE_CHECKING:
    import argparse


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "serve",
        help="replay a recording and publish its lights live over zenoh",
        description=(
            "Replay RECORDING, estimate each frame's lights and publish them on zenoh as JSON "
            "under lightest/<stream>/: lights (per frame), camera and plane (at start, and "
            "answered by queryables like the latest lights), frame (JPEG, with "
            "--publish-frames). Default: a zenoh peer listening on tcp/127.0.0.1:7447 only, no "
            "multicast scouting. Without --loop it exits 0 after the last frame; SIGINT and "
            "SIGTERM stop it cleanly, exit 0. The log ends with how late after its frame was "
            "due each frame's lights were put."
        ),
    )
    add_recording_arguments(parser, topics=False)
    parser.add_argument(
        "--stream",
        type=stream_name,
        default="default",
        help="stream name in the keys (default: %(default)s)",
    )
    pace = parser.add_mutually_exclusive_group()
    pace.add_argument(
        "--realtime",
        dest="realtime",
        action="store_true",
        default=True,
        help="at the recording's own frame rate (default)",
    )
    pace.add_argument(
        "--as-fast-as-possible",
        dest="realtime",
        action="store_false",
        help="as fast as the estimator goes",
    )
    parser.add_argument(
        "--loop", action="store_true", help="replay forever (tracks reset at each wrap)"
    )
    parser.add_argument(
        "--listen",
        nargs="+",
        action="extend",
        default=[],
        type=zenoh_endpoint,
        metavar="ENDPOINT",
        help="zenoh listen endpoints",
    )
    parser.add_argument(
        "--connect",
        nargs="+",
        action="extend",
        default=[],
        type=zenoh_endpoint,
        metavar="ENDPOINT",
        help="zenoh peers or routers",
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        type=Path,
        help="zenoh JSON5 config (default: app/zenoh-peer.json5)",
    )
    parser.add_argument(
        "--publish-frames", action="store_true", help="also publish JPEG color frames"
    )
    parser.add_argument(
        "--wait-subscriber",
        type=finite_number(0),
        default=0.0,
        metavar="S",
        help="wait up to S seconds for a lights subscriber before the first frame",
    )
    add_budget_argument(
        parser,
        default=LIVE_BUDGET,
        meaning=(
            "refinement work per frame the solver takes on, in units of about one search "
            "round (default: %(default)s). Every frame is estimated at once with the lights "
            "where the solver last put them; the solver, in its own process, takes the newest "
            "frame whenever it is free, so a larger budget refines more per frame it solves "
            "and solves fewer frames"
        ),
    )
    parser.add_argument(
        "--cache",
        metavar="DIR",
        type=Path,
        help="shadow-map cache folder, checked before any work (" + CREATED + ")",
    )
    add_rerun_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import zenoh

    from lightest.cli import UsageError
    from lightest.service import ServeOptions, load_config, serve
    from lightest.service.serve import DEFAULT_CONFIG

    writable_folder(args.cache, "--cache")
    check_rerun(args.rerun)
    options = ServeOptions(
        reference_frames=args.reference_frames,
        reference=args.reference,
        frames=args.frames,
        realtime=args.realtime,
        loop=args.loop,
        publish_frames=args.publish_frames,
        wait_subscriber=args.wait_subscriber,
        cache=args.cache,
        budget=args.budget,
        rerun=args.rerun,
    )
    try:
        conf = load_config(args.config, listen=args.listen, connect=args.connect)
        return serve(conf, args.stream, args.recording, options=options)
    except zenoh.ZError as err:
        # Zenoh names neither the option nor the endpoint it could not resolve or bind, and
        # shows a config file's syntax error over several lines.
        given = [f"--listen {' '.join(args.listen)}"] if args.listen else []
        given += [f"--connect {' '.join(args.connect)}"] if args.connect else []
        given.append(f"--config {args.config or DEFAULT_CONFIG}")
        detail = " ".join(str(err).split())
        raise UsageError(f"zenoh ({', '.join(given)}): {detail}") from err
