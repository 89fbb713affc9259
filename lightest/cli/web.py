"""``lightest web --stream NAME``: the stream in a browser page (three.js), over HTTP."""

from __future__ import annotations

import argparse
from pathlib import Path

from lightest.cli.options import add_client_arguments, add_exposure_argument, stream_name
from lightest.composite import load_scene
from lightest.composite.scene import VirtualObject

#: The page's object without --objects: a grey 10 cm box at the plane centre.
DEFAULT_OBJECTS = (VirtualObject("box", (0.0, 0.0), (0.1, 0.1, 0.1), (0.6, 0.6, 0.6)),)


def port_number(text: str) -> int:
    """A TCP port, 0-65535 (0: any free one); argparse reports errors."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        msg = f"expected a port number 0-65535, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return port


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "web",
        help="show a live lightest serve stream in a browser page (three.js)",
        description=(
            "Serve one page at http://HOST:PORT/ that draws the stream with three.js: the "
            "camera frame (lightest serve --publish-frames) as background, the objects of "
            "--objects standing on the plane, lit by one point light per estimated light and "
            "a light probe of the ambient harmonics, their shadows on the real plane. The "
            "page gets lightest/<stream>/{camera,plane,lights,frame} from zenoh as "
            "Server-Sent Events on /events (camera, plane and the latest lights at once on "
            "connecting), says so when the stream has not started, sends an unknown schema "
            "or the connection drops, and reconnects by itself. three.js is served from the "
            "package (make setup puts it there): no network needed. By default a zenoh peer "
            "on loopback only connected to tcp/127.0.0.1:7447, where lightest serve listens "
            "by default. Prints the page's URL; runs until SIGINT/SIGTERM."
        ),
    )
    parser.add_argument(
        "--stream", type=stream_name, default="default", help="stream name (default: default)"
    )
    add_client_arguments(parser, config_example="client.json5")
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the page is served on (default: %(default)s, this machine only)",
    )
    parser.add_argument(
        "--port",
        type=port_number,
        default=8765,
        help="TCP port of the page (default: %(default)s; 0 for any free one)",
    )
    parser.add_argument(
        "--objects",
        metavar="JSON",
        type=Path,
        help="scene.json of the virtual objects (default: a grey 10 cm box at the plane centre)",
    )
    add_exposure_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import zenoh

    from lightest.cli import UsageError
    from lightest.web import WebError, run_web

    objects = DEFAULT_OBJECTS if args.objects is None else load_scene(args.objects)
    try:
        run_web(
            args.stream,
            objects,
            exposure=args.exposure,
            host=args.host,
            port=args.port,
            config=args.config,
            connect=args.connect,
            ready=lambda url: print(f"lightest web: {url}", flush=True),
        )
    except zenoh.ZError as err:
        raise UsageError(f"zenoh: {err}") from err
    except WebError as err:
        raise UsageError(str(err)) from err
    return 0
