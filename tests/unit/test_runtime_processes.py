"""The world's and the agent node's logic without a network.

A stand-in session records the callbacks a process declares; the tests feed it encoded samples
as Zenoh's thread would: counting of bad messages, staleness and its fallback, held commands,
the brake of a robot without a controller, deadline misses.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import require  # noqa: E402

require("msgspec")

from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.runtime.faults import Faults  # noqa: E402
from riskmpc.runtime.node import NodeSpec, _Node  # noqa: E402
from riskmpc.runtime.transport import Inbox, Keys  # noqa: E402
from riskmpc.runtime.world import WorldSpec, _World  # noqa: E402
from riskmpc.wire.messages import Command, Odometry, Plan, encode  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = {"model.kind": "double_integrator", "mpc.horizon": 10, "risk.n_samples": 5}


class FakeSession:
    """Records subscriber callbacks by key expression and what publishers put."""

    def __init__(self) -> None:
        self.callbacks: dict[str, list] = {}
        self.sent: list[tuple[str, bytes]] = []

    def declare_subscriber(self, key, callback):
        self.callbacks.setdefault(key, []).append(callback)
        return object()

    def declare_publisher(self, key, express=True):
        return SimpleNamespace(put=lambda payload: self.sent.append((key, payload)))

    def deliver(self, key: str, payload: bytes) -> None:
        topic = key.rsplit("/", 1)[1]
        for pattern, callbacks in self.callbacks.items():
            if pattern.endswith("/" + topic):
                for callback in callbacks:
                    callback(_Sample(key, payload))


@dataclass
class _Sample:
    key_expr: str
    payload_bytes: bytes

    @property
    def payload(self):
        return SimpleNamespace(to_bytes=lambda: self.payload_bytes)


def test_inbox_drops_and_counts_bad_messages_and_keeps_good_ones():
    session, keys = FakeSession(), Keys("r1")
    inbox = Inbox(session, keys, "odom", Odometry, max_bytes=4096)
    good = Odometry("a1", 2, 0.2, 0, (0.0,) * 6)
    session.deliver(keys.of("a1", "odom"), encode(good))
    session.deliver(keys.of("a1", "odom"), b"\xc1 not msgpack")
    session.deliver(keys.of("a1", "odom"), b"\x00" * 5000)
    session.deliver(keys.of("a1", "odom"), encode(Command("a1", 3, 0.3, 0, (1.0,))))
    session.deliver(keys.of("a2", "odom"), encode(Odometry("a1", 3, 0.3, 0, (9.0,) * 6)))
    assert inbox.stats.received == 1
    assert inbox.stats.dropped_bad == {"malformed": 2, "oversized": 1, "sender_mismatch": 1}
    assert inbox.latest("a1") == good
    assert inbox.latest("a2") is None


def test_inbox_drop_fault_spares_the_senders_it_is_told_to():
    session, keys = FakeSession(), Keys("r1")
    inbox = Inbox(
        session,
        keys,
        "odom",
        Odometry,
        4096,
        drop=0.5,
        rng=np.random.default_rng(0),
        droppable=lambda agent: agent != "a1",
    )
    for k in range(200):
        for agent in ("a1", "a2"):
            session.deliver(
                keys.of(agent, "odom"), encode(Odometry(agent, k, 0.1 * k, 0, (0.0,) * 6))
            )
    assert inbox.stats.received + inbox.stats.dropped_fault == 400
    assert 60 <= inbox.stats.dropped_fault <= 140  # binomial(200, 0.5), ~7 sigma around 100
    assert inbox.latest("a1").seq == 199  # never dropped
    assert inbox.seen("a2") == 199  # a dropped message still counts as come


@pytest.fixture
def node():
    scenario = load_scenario(CROSSING, FAST)
    spec = NodeSpec(scenario.model_dump(mode="json"), "a1", "r1", "tcp/127.0.0.1:1", (), Faults())
    session = FakeSession()
    return _Node(spec, session), session


def _odom(agent, k, position, velocity, dt=0.1):
    return Odometry(agent, k, k * dt, 0, (*position, *velocity))


def test_fresh_neighbour_comes_with_its_plan(node):
    n, session = node
    keys = Keys("r1")
    session.deliver(keys.of("a2", "odom"), encode(_odom("a2", 10, (3.0, 0.2, 1.0), (-1.0, 0, 0))))
    plan = Plan("a2", 9, 0.9, 0, tuple((3.0 - 0.1 * l, 0.2, 1.0) for l in range(11)))
    session.deliver(keys.of("a2", "plan"), encode(plan))
    obs, stale = n.observe(_odom("a1", 10, (-3.0, -0.2, 1.0), (1.0, 0, 0)))
    (neighbour,) = obs.neighbours
    assert stale == ()
    assert neighbour.plan.step == 9
    np.testing.assert_allclose(neighbour.plan.positions, np.asarray(plan.positions))
    np.testing.assert_allclose(neighbour.position, [3.0, 0.2, 1.0])


def test_stale_neighbour_falls_back_to_constant_velocity_from_its_last_odometry(node):
    n, session = node
    keys = Keys("r1")
    session.deliver(keys.of("a2", "odom"), encode(_odom("a2", 10, (3.0, 0.2, 1.0), (-1.0, 0, 0))))
    before = n.report.stale_periods["a2"]
    # The newest message from a2 is from period 10; a1 is now at period 15 (0.5 s > 0.35 s).
    obs, stale = n.observe(_odom("a1", 15, (-2.5, -0.2, 1.0), (1.0, 0, 0)))
    (neighbour,) = obs.neighbours
    assert stale == ("a2",)
    assert neighbour.plan is None
    np.testing.assert_allclose(neighbour.position, [3.0 - 0.5 * 1.0, 0.2, 1.0])
    np.testing.assert_allclose(neighbour.velocity, [-1.0, 0.0, 0.0])
    assert n.report.stale_periods["a2"] == before + 1
    # The agent steps on it without waiting: a command and a plan go out for period 15.
    sent_before = len(session.sent)
    n.step(_odom("a1", 15, (-2.5, -0.2, 1.0), (1.0, 0, 0)))
    topics = [key.rsplit("/", 1)[1] for key, _ in session.sent[sent_before:]]
    assert topics == ["plan", "cmd", "heartbeat"]


def test_paced_world_holds_the_last_command_then_brakes_and_counts_misses():
    # rtf 10: a 0.1 s period lasts 10 ms of wall time.
    scenario = load_scenario(CROSSING, {**FAST, "sim.real_time_factor": 10.0})
    spec = WorldSpec(scenario.model_dump(mode="json"), "r1", "tcp/127.0.0.1:1", Faults())
    session, keys = FakeSession(), Keys("r1")
    world = _World(spec, session, SimpleNamespace(value=0.0), [1, 1], threading.Event())
    world.states = world.plant.reset(seed=0)
    for agent, ax in (("a1", 2.0), ("a2", 0.0)):
        session.deliver(keys.of(agent, "cmd"), encode(Command(agent, 0, 0.0, 0, (ax, 0.0, 0.0))))
    start, start_ns = time.monotonic(), time.time_ns()
    velocity = []
    for k in range(8):
        world._paced_period(k, start, start_ns)
        velocity.append(world.states["a1"][3])
    # Period 0 on time: a = 2 m/s^2 for 0.1 s. Periods 1-2: nothing new, the command is held.
    np.testing.assert_allclose(velocity[:3], [0.2, 0.4, 0.6], atol=1e-9)
    # 3.5 periods after the command came without a newer one, the robot brakes towards rest.
    assert velocity[3] < 2.0 * 0.4 and np.all(np.diff(velocity[4:]) < 0)
    clock = world.clocks["a1"]
    assert clock.commands == 1 and clock.late_commands == 0
    assert clock.deadline_misses == 7  # periods 1..7 never got a command
    assert clock.hold_periods == 5  # periods 3..7 spent (partly) on the brake


def test_barrier_node_sees_the_plans_of_the_previous_period_as_lockstep_does():
    scenario = load_scenario(CROSSING, {**FAST, "sim.real_time_factor": 0})
    spec = NodeSpec(scenario.model_dump(mode="json"), "a1", "r2", "tcp/127.0.0.1:1", (), Faults())
    session, keys = FakeSession(), Keys("r2")
    n = _Node(spec, session)
    session.deliver(keys.of("a2", "odom"), encode(_odom("a2", 10, (3.0, 0.2, 1.0), (-1.0, 0, 0))))
    for k in (9, 10):  # a2 was faster and has already planned period 10
        rows = tuple((3.0 - 0.1 * (k + l), 0.2, 1.0) for l in range(11))
        session.deliver(keys.of("a2", "plan"), encode(Plan("a2", k, 0.1 * k, 0, rows)))
    obs, stale = n.observe(_odom("a1", 10, (-3.0, -0.2, 1.0), (1.0, 0, 0)))
    assert stale == () and obs.neighbours[0].plan.step == 9
