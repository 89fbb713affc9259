"""The secure profile with real zenoh sessions on loopback: TLS with client certificates made
by ``lightest certs`` in the test, and the estimator's access control by certificate CN."""

from __future__ import annotations

import json
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
import zenoh

from lightest.cli import main
from lightest.service.certs import (
    CLIENT_CN,
    COMPOSITOR_CN,
    ESTIMATOR_CN,
    FILES,
    TEMPLATES,
    make_certs,
)
from lightest.service.serve import load_config

if TYPE_CHECKING:
    from collections.abc import Callable

HERE = Path(__file__).resolve().parent
SCHEMAS = HERE.parents[1] / "lightest" / "schemas"


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("certs") / "certs"
    make_certs(folder)
    return folder


def _endpoint() -> str:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tls/127.0.0.1:{sock.getsockname()[1]}"


def _estimator(certs: Path, endpoint: str, *, acl: bool = True) -> zenoh.Session:
    """The estimator's session of the secure profile listening on ``endpoint``."""
    config = load_config(certs / "estimator.json5", listen=[endpoint])
    config.insert_json5("access_control/enabled", json.dumps(acl))
    return zenoh.open(config)


def _client(certs: Path, endpoint: str, role: str = "client") -> zenoh.Session:
    """A session of ``role``'s config (``client``, ``compositor``, or ``estimator``: a second
    estimator)."""
    config = load_config(certs / f"{role}.json5", connect=[endpoint])
    if role == "estimator":
        config.insert_json5("listen/endpoints", "[]")
    return zenoh.open(config)


def _listening(host: str, port: int) -> bool:
    with socket.socket() as sock:
        return sock.connect_ex((host, port)) == 0


def _wait(condition: Callable[[], bool], step: Callable[[], None], timeout: float = 10) -> bool:
    """Run ``step`` until ``condition`` holds (True) or ``timeout`` seconds pass (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        step()
        time.sleep(0.05)
        if condition():
            return True
    return False


def test_certs_writes_keys_private_and_configs_of_its_folder(certs: Path) -> None:
    assert sorted(p.name for p in certs.iterdir()) == sorted(FILES)
    for name in FILES:
        mode = stat.S_IMODE((certs / name).stat().st_mode)
        assert mode == (0o600 if name.endswith(".key") else 0o644), name
    for name in TEMPLATES:
        text = (certs / name).read_text()
        assert '"certs/' not in text
        assert f'"{certs}/ca.pem"' in text
    for role in ("compositor", "client"):
        config = load_config(certs / f"{role}.json5")
        tls = json.loads(config.get_json("transport/link/tls"))
        assert tls["connect_certificate"] == str(certs / f"{role}.pem")
        assert tls["connect_private_key"] == str(certs / f"{role}.key")
    for role, common_name in [
        ("estimator", ESTIMATOR_CN),
        ("compositor", COMPOSITOR_CN),
        ("client", CLIENT_CN),
    ]:
        pem = certs / f"{role}.pem"
        subject = subprocess.run(
            ["openssl", "x509", "-in", str(pem), "-noout", "-subject", "-nameopt", "RFC2253"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        assert subject.strip() == f"subject=CN={common_name}"


def test_templates_name_the_folder_of_make_certs_and_deny_by_default() -> None:
    """``app/`` serves from the checkout as it is after ``make certs``."""
    for name, template in TEMPLATES.items():
        config = load_config(template)
        tls = json.loads(config.get_json("transport/link/tls"))
        paths = [value for value in tls.values() if isinstance(value, str)]
        assert paths and all(path.startswith("certs/") for path in paths), name
        assert tls["enable_mtls"] is True
        assert json.loads(config.get_json("transport/link/protocols")) == ["tls"]
    acl = json.loads(load_config(TEMPLATES["estimator.json5"]).get_json("access_control"))
    assert (acl["enabled"], acl["default_permission"]) == (True, "deny")


def test_certs_refuses_a_folder_it_would_overwrite_or_a_file(
    certs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    new = tmp_path / "new"
    for args, reason in [
        ([str(certs)], "already holds ca.key"),
        ([str(certs / "ca.pem")], "is not a folder"),
        ([str(new), "--host", "a b"], "neither an IP address nor a DNS name"),
    ]:
        assert main(["certs", *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("lightest certs: error: ")
        assert reason in err
        assert len(err.splitlines()) == 1
    assert not new.exists()


def _other_ca_client(tmp_path: Path, certs: Path) -> zenoh.Config:
    """Our client config with the client certificate of another CA (the same CN)."""
    other = tmp_path / "other"
    make_certs(other)
    config = load_config(certs / "client.json5")
    for key in ("connect_private_key", "connect_certificate"):
        path = json.loads(config.get_json(f"transport/link/tls/{key}"))
        config.insert_json5(
            f"transport/link/tls/{key}", json.dumps(path.replace(str(certs), str(other)))
        )
    return config


@pytest.mark.parametrize("peer", ["plain tcp", "no certificate", "another CA's certificate"])
def test_a_peer_without_our_certificate_cannot_connect(
    certs: Path, tmp_path: Path, peer: str
) -> None:
    """As a client it fails to open; as a peer (which keeps trying) it receives nothing of
    what a client with our certificate receives."""
    endpoint = _endpoint()
    if peer == "plain tcp":
        config = zenoh.Config()
        config.insert_json5("connect/endpoints", json.dumps([endpoint.replace("tls/", "tcp/")]))
    elif peer == "no certificate":
        config = load_config(certs / "client.json5", connect=[endpoint])
        config.insert_json5("transport/link/tls/enable_mtls", "false")
        for key in ("connect_private_key", "connect_certificate"):
            config.insert_json5(f"transport/link/tls/{key}", "null")
    else:
        config = _other_ca_client(tmp_path, certs)
        config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    received: dict[str, int] = {"peer": 0, "client": 0}

    def count(who: str) -> Callable[[zenoh.Sample], None]:
        return lambda _sample: received.__setitem__(who, received[who] + 1)

    with _estimator(certs, endpoint) as estimator:
        config.insert_json5("mode", '"client"')
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            zenoh.open(config).close()
        config.insert_json5("mode", '"peer"')
        config.insert_json5("listen/endpoints", "[]")
        config.insert_json5("scouting/multicast/enabled", "false")
        with zenoh.open(config) as rogue, _client(certs, endpoint) as client:
            rogue.declare_subscriber("lightest/s/lights", count("peer"))
            client.declare_subscriber("lightest/s/lights", count("client"))
            put = lambda: estimator.put("lightest/s/lights", b"x")  # noqa: E731
            assert _wait(lambda: received["client"] >= 20, put)
    assert received["peer"] == 0


@pytest.mark.parametrize("acl", [True, False], ids=["access control", "control: none"])
def test_only_the_estimators_put_lights_and_only_the_compositor_composites(
    certs: Path, acl: bool
) -> None:
    """A client's lights and composites, the compositor's lights and a second estimator's
    composites never reach a subscriber; the compositor's composites, a second estimator's
    and the listening estimator's own lights do. Without the access control the forgeries
    arrive: the test sees them."""
    endpoint = _endpoint()
    received: list[tuple[str, bytes]] = []

    def keep(sample: zenoh.Sample) -> None:
        received.append((str(sample.key_expr), sample.payload.to_bytes()))

    with (
        _estimator(certs, endpoint, acl=acl) as estimator,
        _client(certs, endpoint) as subscriber,
        _client(certs, endpoint) as forger,
        _client(certs, endpoint, role="compositor") as compositor,
        _client(certs, endpoint, role="estimator") as second,
    ):
        subscriber.declare_subscriber("lightest/s/**", keep)
        puts = {
            forger: [("lights", b"client"), ("composite", b"client")],
            compositor: [("lights", b"compositor"), ("composite", b"compositor")],
            second: [("lights", b"second"), ("composite", b"second")],
            estimator: [("lights", b"first")],
        }

        def put() -> None:
            for session, messages in puts.items():
                for topic, payload in messages:
                    session.put(f"lightest/s/{topic}", payload)

        sent = {(f"lightest/s/{t}", p) for messages in puts.values() for t, p in messages}
        allowed = {("lightest/s/lights", b"first"), ("lightest/s/lights", b"second")}
        allowed.add(("lightest/s/composite", b"compositor"))
        assert _wait(lambda: (allowed if acl else sent) <= set(received), put)
        put()  # what each sent last, the forgeries among it, has had time to arrive
        time.sleep(0.5)
    assert set(received) == (allowed if acl else sent)


def test_a_client_subscribes_and_queries_but_answers_no_query(certs: Path) -> None:
    endpoint = _endpoint()

    def answer(payload: bytes) -> Callable[[zenoh.Query], None]:
        return lambda query: query.reply(query.key_expr, payload)

    with (
        _estimator(certs, endpoint) as estimator,
        _client(certs, endpoint) as client,
        _client(certs, endpoint) as forger,
    ):
        estimator.declare_queryable("lightest/s/camera", answer(b"camera"))
        forger.declare_queryable("lightest/s/plane", answer(b"forged plane"))
        replies: list[bytes] = []

        def get() -> None:
            for key in ("lightest/s/camera", "lightest/s/plane"):
                replies.extend(
                    r.ok.payload.to_bytes() for r in client.get(key, timeout=0.5) if r.ok
                )

        assert _wait(lambda: b"camera" in replies, get)
        time.sleep(0.5)
        get()
        assert b"forged plane" not in replies
        received: list[bytes] = []
        client.declare_subscriber("lightest/s/lights", lambda s: received.append(b"x"))
        assert _wait(lambda: bool(received), lambda: estimator.put("lightest/s/lights", b"x"))


def test_serve_reaches_a_subscriber_over_tls(short_recording: Path, certs: Path, tmp_path) -> None:
    """``lightest serve`` with the secure profile and a client with the client config: every
    lights message arrives, valid (``lightest bench --suite service`` measures the latency)."""
    endpoint = _endpoint()
    out = tmp_path / "r.json"
    command = [sys.executable, str(HERE / "subscriber.py"), "--schemas", str(SCHEMAS)]
    command += ["--out", str(out), "--config", str(certs / "client.json5")]
    command += ["--connect", endpoint, "--mode", "client", "--expect", "6", "--timeout", "120"]
    serve = [sys.executable, "-m", "lightest", "serve", str(short_recording / "recording.db3")]
    serve += ["--cache", str(short_recording / "cache"), "--config", str(certs / "estimator.json5")]
    serve += ["--listen", endpoint, "--wait-subscriber", "60", "--as-fast-as-possible"]
    server = subprocess.Popen(serve, stderr=subprocess.PIPE, text=True)
    try:
        # A client opens only if the estimator listens already.
        address = endpoint.removeprefix("tls/").rsplit(":", 1)
        assert _wait(lambda: _listening(address[0], int(address[1])), lambda: None, 60)
        client = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
        assert client.stdout.readline().strip() == "ready"
        assert client.wait(timeout=150) == 0
    finally:
        _, err = server.communicate(timeout=60)
    assert server.returncode == 0, err
    report = json.loads(out.read_text())
    assert report["invalid"] == []
    assert len(report["lights"]) == 6
    assert (report["camera"], report["plane"]) == (1, 1)
