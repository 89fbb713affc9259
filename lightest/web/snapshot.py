"""``python -m lightest.web.snapshot RECORDING --frame N --out PNG``: the ``lightest web``
page of a served recording, in a headless Chromium, saved as a picture (``make demo``).

:func:`served` runs ``lightest serve`` (looping, with its JPEG frames) and ``lightest web``
as child processes on free loopback ports; the page is opened in :mod:`lightest.web.browser`
and its canvas taken once it has drawn frame N with that frame's lights, so the picture is
the one ``lightest render`` makes of frame N, drawn by three.js.
"""

from __future__ import annotations

import argparse
import logging
import select
import subprocess
import sys
import tempfile
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING

from lightest.atomic import write_atomic
from lightest.bench.service import free_endpoint
from lightest.web.browser import BrowserError, open_browser

if TYPE_CHECKING:
    from collections.abc import Iterator

log = logging.getLogger(__name__)

#: Seconds ``lightest web`` may take to print its URL (imports on a busy machine).
START_S = 60.0


@dataclass(frozen=True)
class Served:
    """Where a served stream is: serve's zenoh endpoint and the page's URL."""

    endpoint: str
    url: str
    stream: str


@contextmanager
def served(
    recording: str | Path,
    *,
    objects: Path | None = None,
    stream: str = "snapshot",
    cache: Path | None = None,
    exposure: float = 1.0,
) -> Iterator[Served]:
    """``lightest serve RECORDING --loop --publish-frames`` and ``lightest web`` on it, both
    stopped (SIGTERM) after; BrowserError if either ends early or the page never comes up."""
    endpoint = free_endpoint()
    serve = [sys.executable, "-m", "lightest", "serve", str(recording), "--stream", stream]
    serve += ["--listen", endpoint, "--publish-frames", "--loop"]
    serve += [] if cache is None else ["--cache", str(cache)]
    web = [sys.executable, "-m", "lightest", "web", "--stream", stream, "--connect", endpoint]
    web += ["--port", "0", "--exposure", str(exposure)]
    web += [] if objects is None else ["--objects", str(objects)]
    with ExitStack() as stack:
        serve_log = stack.enter_context(tempfile.TemporaryFile())
        web_log = stack.enter_context(tempfile.TemporaryFile())
        server = stack.enter_context(_running(serve, serve_log))
        page = stack.enter_context(_running(web, web_log, stdout=subprocess.PIPE))
        url = _url(page, web_log)
        if server.poll() is not None:
            raise BrowserError(f"lightest serve ended: {_tail(serve_log)}")
        yield Served(endpoint, url, stream)


@contextmanager
def _running(
    command: list[str], errors: IO[bytes], *, stdout: int | None = None
) -> Iterator[subprocess.Popen[bytes]]:
    process = subprocess.Popen(command, stdout=stdout, stderr=errors)
    try:
        yield process
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _url(page: subprocess.Popen[bytes], errors: IO[bytes]) -> str:
    """The URL ``lightest web`` prints once it serves."""
    assert page.stdout is not None
    ready, _, _ = select.select([page.stdout], [], [], START_S)
    line = page.stdout.readline().decode() if ready else ""
    prefix = "lightest web: "
    if not line.startswith(prefix):
        raise BrowserError(f"lightest web did not start: {line.strip()} {_tail(errors)}")
    return line[len(prefix) :].strip()


def _tail(stream: IO[bytes]) -> str:
    stream.seek(0)
    lines = stream.read().decode(errors="replace").strip().splitlines()
    return lines[-1] if lines else "(no output)"


def snapshot(
    recording: str | Path,
    frame: int,
    *,
    objects: Path | None = None,
    cache: Path | None = None,
    exposure: float = 1.0,
    timeout: float = 120.0,
) -> bytes:
    """The page's canvas (PNG) once it has drawn ``frame`` of ``recording``."""
    with (
        served(recording, objects=objects, cache=cache, exposure=exposure) as stream,
        open_browser() as browser,
    ):
        browser.open(stream.url)
        _, picture = browser.capture(frame, timeout=timeout)
    return picture


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lightest.web.snapshot",
        description=(
            "Serve RECORDING (lightest serve --loop --publish-frames), open its lightest web "
            "page in a headless Chromium and save the page's picture of frame N as PNG."
        ),
    )
    parser.add_argument("recording", help="recording file or folder")
    parser.add_argument("--frame", type=int, required=True, metavar="N", help="a served frame")
    parser.add_argument("--out", type=Path, required=True, metavar="PNG", help="picture file")
    parser.add_argument("--objects", type=Path, metavar="JSON", help="scene.json")
    parser.add_argument("--cache", type=Path, metavar="DIR", help="shadow-map cache folder")
    parser.add_argument("--timeout", type=float, default=120.0, metavar="S", help="seconds")
    args = parser.parse_args(argv)
    try:
        picture = snapshot(
            args.recording,
            args.frame,
            objects=args.objects,
            cache=args.cache,
            timeout=args.timeout,
        )
    except BrowserError as err:
        print(f"lightest.web.snapshot: error: {err}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out, lambda out: out.write(picture))
    print(f"wrote the lightest web page's frame {args.frame} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
