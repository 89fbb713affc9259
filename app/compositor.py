"""The live compositor's entry point, ``python -m app.compositor --objects JSON --out DIR
[options]``: ``lightest composite`` (:mod:`lightest.service.compositor`), options and
messages the same."""

from __future__ import annotations

import sys

from lightest.cli import main

if __name__ == "__main__":
    sys.exit(main(["composite", *sys.argv[1:]]))
