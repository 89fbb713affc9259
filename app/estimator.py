"""The live estimator service's entry point, ``python -m app.estimator RECORDING [options]``:
``lightest serve`` (:mod:`lightest.service.serve`), options and messages the same. Its
default zenoh config is ``zenoh-peer.json5`` beside this file."""

from __future__ import annotations

import sys

from lightest.cli import main

if __name__ == "__main__":
    sys.exit(main(["serve", *sys.argv[1:]]))
