"""The ROS 1 bridge's relay and command line without ROS or a network.

A stand-in session feeds the relay encoded samples as Zenoh's thread would, and stand-in
nav_msgs/Odometry objects as rospy's would.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import require  # noqa: E402

require("msgspec")
require("zenoh")

from riskmpc.cli import app  # noqa: E402
from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.ros1.bridge import BridgeSpec, _Bridge  # noqa: E402
from riskmpc.ros1.env import PYTHON_ENV, REEXEC_ENV, rospy_importable  # noqa: E402
from riskmpc.runtime.transport import Keys  # noqa: E402
from riskmpc.wire.messages import Command, Odometry, Plan, decode, encode  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


class _Session:
    def __init__(self) -> None:
        self.callbacks: dict[str, object] = {}
        self.sent: list[tuple[str, bytes]] = []

    def declare_subscriber(self, key, callback):
        self.callbacks[key.rsplit("/", 1)[1]] = callback
        return object()

    def declare_publisher(self, key, express=True):
        return SimpleNamespace(put=lambda payload: self.sent.append((key, payload)))

    def deliver(self, key: str, payload: bytes) -> None:
        sample = SimpleNamespace(key_expr=key, payload=SimpleNamespace(to_bytes=lambda: payload))
        self.callbacks[key.rsplit("/", 1)[1]](sample)


@pytest.fixture
def bridge():
    scenario = load_scenario(CROSSING)
    spec = BridgeSpec(scenario.model_dump(mode="json"), "r1", "", (), ("a1",), "")
    session = _Session()
    return _Bridge(spec, session), session


def test_relay_queues_the_runs_messages_and_counts_what_it_cannot_mirror(bridge):
    relay, session = bridge
    keys = Keys("r1")
    odom = Odometry("a1", 3, 0.3, 0, tuple(range(12)))
    plan = Plan("a2", 3, 0.3, 0, ((0.0, 0.0, 1.0),) * 21)
    command = Command("a1", 3, 0.3, 0, (1.0, 0.0, 0.0, 0.0))
    session.deliver(keys.of("a1", "odom"), encode(odom))
    session.deliver(keys.of("a2", "plan"), encode(plan))
    session.deliver(keys.of("a1", "cmd"), encode(command))
    session.deliver(keys.of("zz", "odom"), encode(Odometry("zz", 3, 0.3, 0, (0.0,) * 12)))
    session.deliver(keys.of("a1", "odom"), encode(Odometry("a1", 4, 0.4, 0, (0.0,) * 6)))
    session.deliver(keys.of("a1", "cmd"), encode(Command("a1", 4, 0.4, 0, (1.0,))))
    queued = [relay.pending.get_nowait() for _ in range(relay.pending.qsize())]
    assert queued == [("odom", "a1", odom), ("plan", "a2", plan), ("cmd", "a1", command)]
    assert relay.inboxes["odom"].stats.dropped_bad == {"unknown_agent": 1, "wrong_shape": 1}
    assert relay.inboxes["cmd"].stats.dropped_bad == {"wrong_shape": 1}


def _ros_odometry(stamp: float, position, orientation=(0.0, 0.0, 0.0, 1.0)):
    v = lambda x, y, z: SimpleNamespace(x=x, y=y, z=z)  # noqa: E731
    pose = SimpleNamespace(position=v(*position), orientation=SimpleNamespace(
        x=orientation[0], y=orientation[1], z=orientation[2], w=orientation[3]))  # fmt: skip
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(to_sec=lambda: stamp)),
        pose=SimpleNamespace(pose=pose),
        twist=SimpleNamespace(twist=SimpleNamespace(linear=v(0.5, 0, 0), angular=v(0, 0, 0))),
    )


def test_odometry_from_ros_becomes_the_agents_odometry_of_the_stamps_period(bridge):
    relay, session = bridge
    relay.commands_seen["a1"] = 4
    relay._forward_odometry("a1", _ros_odometry(0.5, (1.0, 2.0, 3.0)))
    relay._forward_odometry("a1", _ros_odometry(0.75, (1.1, 2.0, 3.0)))
    relay._forward_odometry("a1", _ros_odometry(-0.1, (1.0, 2.0, 3.0)))
    relay._forward_odometry("a1", _ros_odometry(0.8, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 0.0)))
    relay._forward_odometry("a1", _ros_odometry(0.9, (float("nan"), 2.0, 3.0)))
    keys = {key for key, _ in session.sent}
    assert keys == {"riskmpc/r1/a1/odom"}
    sent = [decode(payload, Odometry, 65536) for _, payload in session.sent]
    assert [(m.seq, m.stamp, m.commanded) for m in sent] == [(5, 0.5, True), (7, 0.75, False)]
    np.testing.assert_allclose(sent[0].state[:6], [1, 2, 3, 0.5, 0, 0], rtol=0, atol=1e-12)
    assert relay.report.odom_in_received == 5 and relay.report.odom_in_forwarded == 2
    assert relay.report.odom_in_dropped == {"bad_stamp": 1, "bad_value": 2}


@pytest.mark.skipif(rospy_importable(), reason="this interpreter imports rospy: nothing to find")
def test_cli_without_ros_says_how_to_make_the_environment(monkeypatch):
    monkeypatch.setenv(PYTHON_ENV, "/nonexistent/python")
    monkeypatch.delenv(REEXEC_ENV, raising=False)
    result = CliRunner().invoke(app, ["ros1-bridge", str(CROSSING), "--run", "r1"])
    output = " ".join(result.output.split())  # rich wraps long lines
    assert result.exit_code == 2
    assert "no ROS 1 interpreter at $RISKMPC_ROS_PYTHON=/nonexistent/python" in output
    assert "make ros1" in output and "Traceback" not in output
    monkeypatch.setenv(REEXEC_ENV, "1")  # already re-executed: never again
    result = CliRunner().invoke(app, ["ros1-bridge", str(CROSSING), "--run", "r1"])
    assert result.exit_code == 2 and "cannot import rospy" in " ".join(result.output.split())


@pytest.mark.parametrize(
    ("args", "text"),
    [
        (["--run", "r1", "--odom-from-ros", "a1,a9"], "unknown agents ['a9']"),
        (["--run", ""], "must not be empty"),
        (["--run", "r1", "--set", "mpc.dt=-1"], "mpc.dt"),
    ],
)
def test_cli_rejects_bad_bridge_options_before_looking_for_ros(args, text, monkeypatch):
    monkeypatch.setenv(PYTHON_ENV, "/nonexistent/python")
    result = CliRunner().invoke(app, ["ros1-bridge", str(CROSSING), *args])
    output = " ".join(result.output.split())
    assert result.exit_code == 2
    assert text in output and "RISKMPC_ROS_PYTHON" not in output
