"""``lightest web``: a ``lightest serve`` stream in a browser page drawn with three.js.

:mod:`lightest.web.server` relays the stream's zenoh messages to the page as Server-Sent
Events and serves the page (``static/``), whose script uses only what docs/topics.md tells
a client author. three.js comes pinned into ``static/three/`` with ``make setup``.
"""

from __future__ import annotations

from lightest.web.server import WebError, run_web

__all__ = ["WebError", "run_web"]
