"""Put the pinned three.js into the package (``make setup``): ``lightest web``'s page needs it
and must work with no network, so it is served from ``lightest/web/static/three/``.

The npm tarball is checked against its registry integrity (sha512) before anything is
extracted; the files are written atomically, and a run with them in place does nothing.
Only the module build (``three.module.js`` and the ``three.core.js`` it imports) and the
licence are kept; git ignores the folder.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import io
import sys
import tarfile
import urllib.request
from pathlib import Path

from lightest.atomic import write_atomic

VERSION = "0.187.0"
#: ``npm view three@0.187.0 dist.integrity``: the tarball's sha512, base64.
INTEGRITY = (
    "sha512-"
    "Qiu7R+Cmh8CstZsY1uJOSWnVlfo7ZtNLV7mF8Jltk3LB3AtDu9cRZlcnRKkAk8Y4z6KKw35z7Y7Urd7jWY8etA=="
)
URL = f"https://registry.npmjs.org/three/-/three-{VERSION}.tgz"
#: Tarball member -> file name in the destination.
MEMBERS = {
    "package/build/three.module.js": "three.module.js",
    "package/build/three.core.js": "three.core.js",
    "package/LICENSE": "LICENSE",
}
DEST = Path(__file__).resolve().parents[1] / "lightest" / "web" / "static" / "three"


def fetch(dest: Path) -> bool:
    """Put the files in ``dest`` unless the pinned version is there; True if it fetched."""
    stamp = dest / "VERSION"
    present = all((dest / name).is_file() for name in MEMBERS.values())
    if present and stamp.is_file() and stamp.read_text().strip() == VERSION:
        return False
    with urllib.request.urlopen(URL, timeout=60) as response:
        tarball = response.read()
    digest = "sha512-" + base64.b64encode(hashlib.sha512(tarball).digest()).decode()
    if digest != INTEGRITY:
        msg = f"{URL}: integrity {digest} is not the pinned {INTEGRITY}"
        raise SystemExit(msg)
    dest.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(tarball), mode="r:gz") as archive:
        for member, name in MEMBERS.items():
            source = archive.extractfile(member)
            if source is None:
                msg = f"{URL}: no file {member}"
                raise SystemExit(msg)
            data = source.read()
            write_atomic(dest / name, lambda out, data=data: out.write(data))
    write_atomic(stamp, lambda out: out.write(f"{VERSION}\n".encode()))
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dest", type=Path, default=DEST, help="folder (default: %(default)s)")
    args = parser.parse_args()
    if fetch(args.dest):
        print(f"three.js {VERSION} in {args.dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
