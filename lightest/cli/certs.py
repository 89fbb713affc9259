"""``lightest certs DIR``: a local CA, certificates and configs of the secure profile."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lightest.service.certs import CLIENT_CN, COMPOSITOR_CN, DAYS, ESTIMATOR_CN

if TYPE_CHECKING:
    import argparse


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "certs",
        help="make a local CA and the certificates of the secure zenoh profile (for testing)",
        description=(
            "Write into DIR (created if missing) a local certificate authority (ca.pem, "
            f"ca.key), the estimator's certificate (estimator.pem/.key, CN {ESTIMATOR_CN}, "
            "for localhost, 127.0.0.1, ::1 and each --host), the compositor's "
            f"(compositor.pem/.key, CN {COMPOSITOR_CN}) and a client's (client.pem/.key, "
            f"CN {CLIENT_CN}), valid {DAYS} days, keys readable by their owner only; and "
            "estimator.json5, compositor.json5 and client.json5, the secure profile's zenoh "
            "configs naming them: lightest serve --config DIR/estimator.json5, lightest "
            "composite --config DIR/compositor.json5, other subscribers --config "
            "DIR/client.json5. Over TLS with client certificates, only the estimator's "
            "identity may put on lightest/**, except lightest/*/composite, where only the "
            "compositor's may; a client subscribes and queries. Never overwrites: a DIR that "
            "holds any of these files is an error. Needs the openssl command (OpenSSL 3)."
        ),
    )
    parser.add_argument("dir", metavar="DIR", type=Path, help="output folder")
    parser.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NAME",
        help=(
            "another DNS name or IP address clients reach the estimator by, for a deployment "
            "across machines (repeatable)"
        ),
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from lightest.cli import UsageError
    from lightest.service.certs import CertsError, make_certs

    try:
        make_certs(args.dir, hosts=args.host)
    except CertsError as err:
        raise UsageError(str(err)) from err
    print(f"wrote the CA, estimator, compositor and client certificates and configs to {args.dir}")
    return 0
