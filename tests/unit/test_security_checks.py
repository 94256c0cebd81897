"""The security checks made before a run starts (runtime/security.py): which endpoints fit the
run's settings, and whether every process has its certificate. Pure functions, no network;
tests/integration/test_security.py runs mutual TLS and the ACL over Zenoh."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from riskmpc.config import load_scenario
from riskmpc.runtime.security import check_endpoints, check_security, secure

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


def test_an_address_that_hides_loopback_behind_a_slash_is_refused(runtime):
    # The host is everything between the scheme and the last colon: an address with a
    # second slash is no loopback address, whichever of its parts looks like one.
    for listen in ("tcp/127.0.0.1:7447/10.0.0.1:1", "tcp/10.0.0.1:1/127.0.0.1:7447"):
        with pytest.raises(ValueError, match=f"listen {re.escape(listen)}: off loopback"):
            check_endpoints(listen, [], runtime)


class _Config:
    """Stands in for a zenoh.Config: records what is inserted."""

    def __init__(self) -> None:
        self.inserted: dict[str, object] = {}

    def insert_json5(self, path: str, value: str) -> None:
        self.inserted[path] = json.loads(value)


def test_tls_uses_the_processs_own_certificate_and_the_runs_acl(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    for name in ("ca.pem", "a1.pem", "a1.key", "a2.pem", "a2.key"):
        (real / name).write_text("x")
    (tmp_path / "link").symlink_to(real)  # the paths given to Zenoh are resolved
    runtime = load_scenario(CROSSING, {"runtime.tls_dir": str(tmp_path / "link")}).runtime
    config = _Config()
    secure(config, runtime, "a2", "r9", ["a1", "a2"])
    assert config.inserted["transport/link/tls"] == {
        "root_ca_certificate": str(real / "ca.pem"),
        "listen_private_key": str(real / "a2.key"),
        "listen_certificate": str(real / "a2.pem"),
        "connect_private_key": str(real / "a2.key"),
        "connect_certificate": str(real / "a2.pem"),
        "enable_mtls": True,
        "verify_name_on_connect": False,
    }
    acl = config.inserted["access_control"]
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    puts = {r["id"]: r["key_exprs"] for r in acl["rules"]}
    assert "riskmpc/r9/a1/**" in puts["puts-a1"] and "riskmpc/r9/a2/**" in puts["puts-a2"]
    names = {s["id"]: s.get("cert_common_names") for s in acl["subjects"]}
    assert names["agent-a1"] == ["riskmpc-a1"] and names["world"] == ["riskmpc-world"]
    # Without TLS nothing is put into the config.
    plain = _Config()
    secure(plain, load_scenario(CROSSING).runtime, "a2", "r9", ["a1", "a2"])
    assert plain.inserted == {}


def test_every_missing_file_is_named_at_once(tmp_path):
    scenario = load_scenario(CROSSING, {"runtime.tls_dir": str(tmp_path)})
    with pytest.raises(ValueError) as refused:
        check_security(scenario, ["a1"])
    missing = ", ".join(str(tmp_path / n) for n in ("ca.pem", "a1.pem", "a1.key"))
    assert str(refused.value) == (
        f"runtime.tls_dir: {missing} not found (`riskmpc certs` writes them)"
    )
