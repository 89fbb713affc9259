"""The live light service (``lightest serve``) and its compositor client (``lightest composite``).

Messages (lights, camera and plane as JSON) are built purely in :mod:`lightest.service.messages`,
each naming its JSON Schema, shipped in ``lightest/schemas``; the zenoh side is
:mod:`lightest.service.serve` and :mod:`lightest.service.compositor`. ``app/`` holds their
entry points and zenoh config.
"""

from __future__ import annotations

from lightest.service.compositor import run_compositor
from lightest.service.messages import stream_keys
from lightest.service.serve import ServeOptions, load_config, serve

__all__ = ["ServeOptions", "load_config", "run_compositor", "serve", "stream_keys"]
