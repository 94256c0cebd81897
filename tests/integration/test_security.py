"""Authenticated zenoh runs: certificates, mutual TLS, the access-control list, open ports."""

from __future__ import annotations

import stat
import threading
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from conftest import require

require("zenoh")
require("msgspec")
x509 = require("cryptography.x509")

from riskmpc.cli import app  # noqa: E402
from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.runtime.launch import run_zenoh  # noqa: E402
from riskmpc.runtime.security import (  # noqa: E402
    WORLD,
    make_certificates,
    run_session_config,
)
from riskmpc.runtime.transport import free_ports, open_session  # noqa: E402
from riskmpc.types import ExitStatus  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = {"model.kind": "double_integrator", "mpc.horizon": 10, "sim.real_time_factor": 0}


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    folder = tmp_path_factory.mktemp("certs")
    make_certificates(folder, [WORLD, "a1", "a2"])
    return folder


def test_certificates_are_signed_by_the_run_ca_and_name_each_process(certificates):
    ca = x509.load_pem_x509_certificate((certificates / "ca.pem").read_bytes())
    for name in (WORLD, "a1", "a2"):
        cert = x509.load_pem_x509_certificate((certificates / f"{name}.pem").read_bytes())
        cert.verify_directly_issued_by(ca)  # raises if the CA did not sign it
        cn = cert.subject.get_attributes_for_oid(x509.oid.NameOID.COMMON_NAME)[0].value
        assert cn == f"riskmpc-{name}"
        mode = stat.S_IMODE((certificates / f"{name}.key").stat().st_mode)
        assert mode == 0o600
    with pytest.raises(FileExistsError, match="ca.pem exists"):
        make_certificates(certificates, ["a3"])


def test_the_cli_refuses_endpoints_that_do_not_fit_the_security_settings():
    # (tests/unit/test_security_checks.py checks the endpoints themselves.)
    done = CliRunner().invoke(
        app,
        ["run", str(CROSSING), "--runtime", "zenoh", "--out", "unused"]
        + ["--set", "runtime.listen_host=0.0.0.0"],
    )
    assert done.exit_code == 2 and "--insecure" in " ".join(done.output.split())
    assert not Path("unused").exists()
    done = CliRunner().invoke(
        app,
        ["agent", str(CROSSING), "--id", "a1", "--run", "r", "--tls-dir", "/certs"]
        + ["--connect", "tcp/10.0.0.1:7447"],
    )
    assert done.exit_code == 2 and "every endpoint is tls/HOST:PORT" in " ".join(
        done.output.split()
    )


class _Peer:
    """A Zenoh session of the run as process `name`, recording what it receives."""

    def __init__(self, scenario, name: str, connect: list[str], run: str = "r") -> None:
        self.endpoint = f"tls/127.0.0.1:{free_ports(1)[0]}"
        config = run_session_config(self.endpoint, connect, scenario, name, run)
        self._session = open_session(config)
        self.session = self._session.__enter__()
        self.received: list[str] = []
        self.arrived = threading.Condition()

        def on_sample(sample) -> None:
            with self.arrived:
                self.received.append(f"{sample.key_expr}={sample.payload.to_bytes().decode()}")
                self.arrived.notify_all()

        self.sub = self.session.declare_subscriber("riskmpc/r/**", on_sample)

    def wait_for(self, entry: str, timeout: float = 20.0) -> bool:
        with self.arrived:
            return self.arrived.wait_for(lambda: entry in self.received, timeout)

    def close(self) -> None:
        self.sub.undeclare()
        self._session.__exit__(None, None, None)


def _until_linked(a: _Peer, b: _Peer, timeout: float = 20.0) -> None:
    """Until b hears a (the TLS handshake and the subscription declarations take a moment)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        a.session.put("riskmpc/r/probe/hello", b"x")
        if b.wait_for("riskmpc/r/probe/hello=x", 0.2):
            return
    raise AssertionError("the peers did not link within 20 s")


def test_the_acl_lets_each_process_put_only_its_own_keys_and_strangers_cannot_join(
    certificates, tmp_path
):
    """Over mutual TLS: agent a1's own keys reach the world and a2, another agent's keys put by
    a1 are denied, the world's odometry gets through, and a peer whose certificate another CA
    signed (with a1's name) links to nobody."""
    scenario = load_scenario(CROSSING, {**FAST, "runtime.tls_dir": str(certificates)})
    world = _Peer(scenario, WORLD, [])
    a1 = _Peer(scenario, "a1", [world.endpoint])
    a2 = _Peer(scenario, "a2", [world.endpoint, a1.endpoint])
    rogue_dir = tmp_path / "rogue"
    make_certificates(rogue_dir, [WORLD, "a1", "a2"])
    rogue_scenario = load_scenario(CROSSING, {**FAST, "runtime.tls_dir": str(rogue_dir)})
    rogue = _Peer(rogue_scenario, "a1", [world.endpoint, a1.endpoint, a2.endpoint])
    try:
        # The probe key is no agent's: nobody may put it, so the link check uses the world's.
        world.session.put("riskmpc/r/a1/odom", b"probe")
        assert a1.wait_for("riskmpc/r/a1/odom=probe") and a2.wait_for("riskmpc/r/a1/odom=probe")
        denied = ["riskmpc/r/a2/plan", "riskmpc/r/a2/odom", "riskmpc/r/a2/cmd"]
        for key in denied:
            a1.session.put(key, b"forged")
        rogue.session.put("riskmpc/r/a1/cmd", b"rogue")
        world.session.put("riskmpc/r/a2/plan", b"world")  # the world has no plans
        # Then a1's own keys, after the forged ones on the same link: once these are in, the
        # forged ones would have been too.
        for key in ("riskmpc/r/a1/plan", "riskmpc/r/a1/cmd", "riskmpc/r/a1/odom"):
            a1.session.put(key, b"own")
            assert world.wait_for(f"{key}=own") and a2.wait_for(f"{key}=own")
        world.session.put("riskmpc/r/a2/odom", b"last")
        assert a2.wait_for("riskmpc/r/a2/odom=last") and a1.wait_for("riskmpc/r/a2/odom=last")
        # (A session's own puts reach its own subscribers: the ACL is about what comes in.)
        for peer, forged in ((world, ("=forged", "=rogue")), (a1, ("=rogue", "=world"))):
            assert not [r for r in peer.received if r.endswith(forged)]
        assert not [r for r in a2.received if r.endswith(("=forged", "=rogue", "=world"))]
        linked = {str(z) for z in rogue.session.info.peers_zid()}
        assert not linked, f"the stranger linked to {linked}"
        assert str(rogue.session.info.zid()) not in {str(z) for z in world.session.info.peers_zid()}
        assert len(list(world.session.info.peers_zid())) == 2  # a1 and a2
    finally:
        for peer in (rogue, a2, a1, world):
            peer.close()


def test_a_zenoh_run_over_mutual_tls_reaches_its_goals(certificates):
    scenario = load_scenario(CROSSING, {**FAST, "runtime.tls_dir": str(certificates)})
    run = run_zenoh(scenario)
    assert run.rollout.exit_status is ExitStatus.GOAL_REACHED
    assert run.runtime["security"] == "mtls+acl"
    assert run.runtime["world_endpoint"].startswith("tls/127.0.0.1:")
    assert all(a["commands_received"] > 10 for a in run.runtime["agents"].values())


def test_a_run_with_a_missing_certificate_is_refused_before_it_starts(tmp_path):
    make_certificates(tmp_path, [WORLD, "a1"])  # none for a2
    done = CliRunner().invoke(
        app,
        ["run", str(CROSSING), "--runtime", "zenoh", "--tls-dir", str(tmp_path)]
        + ["--out", str(tmp_path / "run")],
    )
    assert done.exit_code == 2, done.output
    assert "a2.pem" in done.output and "riskmpc certs" in " ".join(done.output.split())
    summary = tmp_path / "run" / "summary.json"
    assert not summary.exists()
