"""A local certificate authority and the certificates of the secure profile (``lightest certs``).

The secure profile (``app/zenoh-secure-*.json5``) runs zenoh over TLS with client certificates
and access control by certificate common name: only :data:`ESTIMATOR_CN` may put on
``lightest/**`` but ``lightest/*/composite``, where only :data:`COMPOSITOR_CN` may (its
pictures); :data:`CLIENT_CN` may subscribe and query only, so a client cannot forge either.
:func:`make_certs` writes a CA, a certificate of each identity signed by it, and a config of
each with the folder's absolute paths filled in. It calls the ``openssl`` command (OpenSSL
3), so no Python crypto package is needed; the P-256 keys are written in a private temporary
folder and moved into place readable by their owner only.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = [
    "CLIENT_CN",
    "COMPOSITOR_CN",
    "ESTIMATOR_CN",
    "FILES",
    "TEMPLATES",
    "CertsError",
    "make_certs",
]

#: Common names the access control of ``zenoh-secure-estimator.json5`` knows.
ESTIMATOR_CN = "lightest-estimator"
COMPOSITOR_CN = "lightest-compositor"
CLIENT_CN = "lightest-client"
CA_CN = "lightest local CA"
#: Validity of the certificates (days): they are for testing, made again in a second.
DAYS = 365

_APP = Path(__file__).resolve().parents[2] / "app"
#: The configs written beside the certificates, from these templates of ``app/``.
TEMPLATES = {
    "estimator.json5": _APP / "zenoh-secure-estimator.json5",
    "compositor.json5": _APP / "zenoh-secure-compositor.json5",
    "client.json5": _APP / "zenoh-secure-client.json5",
}
#: Every file :func:`make_certs` writes.
FILES = (
    "ca.key",
    "estimator.key",
    "compositor.key",
    "client.key",
    "ca.pem",
    "estimator.pem",
    "compositor.pem",
    "client.pem",
    *TEMPLATES,
)
#: The folder of the certificates in the templates (``make certs`` writes there).
_TEMPLATE_FOLDER = '"certs/'
#: The names localhost reaches the estimator by, always in its certificate.
_LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
_DNS_NAME = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?:\.(?!-)[A-Za-z0-9-]{1,63})*\.?")
_NEW_KEY = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]


class CertsError(Exception):
    """The certificates could not be made; a one-line reason."""


def make_certs(folder: Path, *, hosts: Sequence[str] = ()) -> list[Path]:
    """Write :data:`FILES` into ``folder`` (created if missing) and return their paths.

    The estimator's certificate names localhost and ``hosts`` (DNS names or IP addresses),
    as a client checks the name it connects to. An existing file of :data:`FILES` is never
    overwritten: a new CA would void the certificates already handed out.
    """
    names = dict.fromkeys([*_LOCAL_HOSTS, *hosts])
    san = ",".join(_alt_name(host) for host in names)
    openssl = shutil.which("openssl")
    if openssl is None:
        msg = "openssl not found on PATH (it makes the certificates)"
        raise CertsError(msg)
    if folder.exists() and not folder.is_dir():
        msg = f"{folder} is not a folder"
        raise CertsError(msg)
    there = [name for name in FILES if (folder / name).exists()]
    if there:
        msg = f"{folder} already holds {', '.join(there)}: give an empty or new folder"
        raise CertsError(msg)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".certs.", dir=folder) as work:
            _write(Path(work), folder.resolve(), openssl, san)
            for name in FILES:
                os.replace(Path(work) / name, folder / name)
    except OSError as err:
        msg = f"{folder}: {err.strerror or err}"
        raise CertsError(msg) from err
    return [folder / name for name in FILES]


def _alt_name(host: str) -> str:
    """``host`` as a subjectAltName entry; a bad one is a :class:`CertsError`."""
    try:
        return f"IP:{ipaddress.ip_address(host)}"
    except ValueError:
        if _DNS_NAME.fullmatch(host) and len(host) <= 253:
            return f"DNS:{host}"
    msg = f"host {host!r} is neither an IP address nor a DNS name"
    raise CertsError(msg)


def _write(work: Path, folder: Path, openssl: str, san: str) -> None:
    """Every file of :data:`FILES` into the private folder ``work``, configs naming ``folder``."""
    _certificate(openssl, work, "ca", CA_CN, ["keyUsage=critical,keyCertSign,cRLSign"])
    # The estimator's certificate serves its listener and its --connect to another estimator.
    identities = {
        "estimator": (ESTIMATOR_CN, "serverAuth,clientAuth", san),
        "compositor": (COMPOSITOR_CN, "clientAuth", f"DNS:{COMPOSITOR_CN}"),
        "client": (CLIENT_CN, "clientAuth", f"DNS:{CLIENT_CN}"),
    }
    for name, (common_name, usage, alt_names) in identities.items():
        extensions = [
            "basicConstraints=critical,CA:FALSE",
            "keyUsage=critical,digitalSignature",
            f"extendedKeyUsage={usage}",
            f"subjectAltName={alt_names}",
        ]
        _certificate(openssl, work, name, common_name, extensions, signed=True)
    prefix = '"' + json.dumps(f"{folder}{os.sep}")[1:-1]
    for name, template in TEMPLATES.items():
        (work / name).write_text(
            template.read_text(encoding="utf-8").replace(_TEMPLATE_FOLDER, prefix),
            encoding="utf-8",
        )
    for name in FILES:
        (work / name).chmod(0o600 if name.endswith(".key") else 0o644)


def _certificate(
    openssl: str,
    work: Path,
    name: str,
    common_name: str,
    extensions: list[str],
    *,
    signed: bool = False,
) -> None:
    """``work/name.key`` and ``work/name.pem``, self-signed or ``signed`` by ``work/ca``."""
    command = ["req", "-x509", *_NEW_KEY, "-days", str(DAYS), "-subj", f"/CN={common_name}"]
    command += ["-keyout", str(work / f"{name}.key"), "-out", str(work / f"{name}.pem")]
    if signed:
        command += ["-CA", str(work / "ca.pem"), "-CAkey", str(work / "ca.key")]
    for extension in extensions:
        command += ["-addext", extension]
    _openssl(openssl, command)


def _openssl(openssl: str, args: list[str]) -> None:
    """Run ``openssl args``; its last line of complaint is the error."""
    result = subprocess.run([openssl, *args], capture_output=True, text=True, check=False)
    if result.returncode != 0:
        lines = result.stderr.strip().splitlines() or [f"exit status {result.returncode}"]
        msg = f"openssl {args[0]}: {lines[-1]}"
        raise CertsError(msg)
