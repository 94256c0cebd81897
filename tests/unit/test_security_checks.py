"""The security checks made before a run starts (runtime/security.py): which endpoints fit the
run's settings, and whether every process has its certificate. Pure functions, no network;
tests/integration/test_security.py runs mutual TLS and the ACL over Zenoh."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from riskmpc.config import load_scenario
from riskmpc.runtime.security import check_endpoints, check_security

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
OPEN = (
    "off loopback every process must authenticate; set runtime.tls_dir to a folder of "
    "`riskmpc certs`, or allow an open port with --insecure (runtime.insecure)"
)


@pytest.fixture
def runtime():
    return load_scenario(CROSSING).runtime


def test_listening_off_loopback_needs_tls_or_insecure(runtime):
    with pytest.raises(ValueError) as refused:
        check_endpoints("tcp/0.0.0.0:7447", [], runtime)
    assert str(refused.value) == f"listen tcp/0.0.0.0:7447: {OPEN}"
    check_endpoints("tcp/127.0.0.1:7447", [], runtime)
    # Loopback by name, by any 127/8 address and by IPv6 (bracketed); a host name that is not
    # localhost may resolve anywhere, so it is refused like an address off loopback.
    for host in ("localhost", "127.0.0.5", "[::1]"):
        check_endpoints(f"tcp/{host}:7447", [], runtime)
    for host in ("example.org", "10.0.0.1", "[fe80::1]", "LOCALHOST.example"):
        with pytest.raises(ValueError, match=f"listen tcp/{re.escape(host)}:7447: off loopback"):
            check_endpoints(f"tcp/{host}:7447", [], runtime)
    # Connecting to another machine is no open port of ours.
    check_endpoints("tcp/127.0.0.1:7447", ["tcp/10.0.0.1:7447"], runtime)
    check_endpoints("tcp/0.0.0.0:7447", [], runtime.model_copy(update={"insecure": True}))
    # With TLS every peer authenticates, so any address may listen.
    check_endpoints("tls/0.0.0.0:7447", ["tls/10.0.0.1:7447"], _secured(runtime))


def _secured(runtime, folder: str = "/certs"):
    return runtime.model_copy(update={"tls_dir": folder})


@pytest.mark.parametrize(
    ("tls", "listen", "connect", "bad"),
    [
        (True, "tls/0.0.0.0:7447", ["tls/10.0.0.2:7447", "tcp/10.0.0.1:7447"], "tcp/10.0.0.1:7447"),
        (True, "tcp/127.0.0.1:7447", [], "tcp/127.0.0.1:7447"),
        (False, "tls/127.0.0.1:7447", [], "tls/127.0.0.1:7447"),
        (False, "tcp/127.0.0.1:7447", ["tls/10.0.0.1:7447"], "tls/10.0.0.1:7447"),
    ],
)
def test_every_endpoint_has_the_runs_scheme(runtime, tls, listen, connect, bad):
    settings = _secured(runtime) if tls else runtime
    why, scheme = ("is set", "tls") if tls else ("is not set", "tcp")
    with pytest.raises(ValueError) as refused:
        check_endpoints(listen, connect, settings)
    assert str(refused.value) == (
        f"endpoint {bad}: runtime.tls_dir {why}, so every endpoint is {scheme}/HOST:PORT"
    )


def test_a_run_is_refused_before_it_starts_without_each_processs_certificate(tmp_path):
    scenario = load_scenario(CROSSING, {"runtime.tls_dir": str(tmp_path)})
    for name in ("ca.pem", "world.pem", "world.key", "a1.pem", "a1.key", "a2.pem"):
        (tmp_path / name).write_text("x")
    check_security(scenario, ["world", "a1"])
    with pytest.raises(ValueError) as refused:
        check_security(scenario, ["world", "a1", "a2"])
    assert str(refused.value) == (
        f"runtime.tls_dir: {tmp_path / 'a2.key'} not found (`riskmpc certs` writes them)"
    )
    (tmp_path / "ca.pem").unlink()
    with pytest.raises(ValueError) as refused:
        check_security(scenario, ["a1"])
    assert str(refused.value).startswith(f"runtime.tls_dir: {tmp_path / 'ca.pem'} not found")
    # Without TLS only the listen host is looked at: no certificate is needed.
    check_security(load_scenario(CROSSING), ["a9"])
    off = load_scenario(CROSSING, {"runtime.listen_host": "0.0.0.0"})
    with pytest.raises(ValueError, match=re.escape(f"listen tcp/0.0.0.0:0: {OPEN}")):
        check_security(off, [])
    # With TLS the process listens on tls/HOST, which may be off loopback.
    secured = off.model_copy(update={"runtime": _secured(off.runtime, str(tmp_path))})
    (tmp_path / "ca.pem").write_text("x")
    check_security(secured, ["a1"])
