"""The world's and the agent node's logic without a network.

A stand-in session records the callbacks a process declares; the tests feed it encoded samples
as Zenoh's thread would: counting of bad messages, staleness and its fallback, held commands,
the brake of a robot without a controller, deadline misses.
"""

from __future__ import annotations

import json
import os
import signal
import socket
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
from riskmpc.runtime import node as node_module  # noqa: E402
from riskmpc.runtime.faults import Faults  # noqa: E402
from riskmpc.runtime.node import NodeSpec, _Node  # noqa: E402
from riskmpc.runtime.transport import Inbox, Keys  # noqa: E402
from riskmpc.runtime.world import WorldSpec, _World  # noqa: E402
from riskmpc.wire.messages import Command, Heartbeat, Odometry, Plan, decode, encode  # noqa: E402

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


def _spec(scenario, run="r1", faults=None, incarnation=0, odom_from_ros2=False) -> NodeSpec:
    """Agent a1's process of `scenario`, listening on a port nobody connects to."""
    return NodeSpec(
        scenario.model_dump(mode="json"),
        "a1",
        run,
        "tcp/127.0.0.1:1",
        (),
        faults or Faults(),
        incarnation,
        odom_from_ros2,
    )


def _node(settings=None, run="r1", faults=None, incarnation=0):
    """Agent a1's node of the crossing (FAST, with `settings`) on a stand-in session."""
    scenario = load_scenario(CROSSING, {**FAST, **(settings or {})})
    spec = _spec(scenario, run, faults, incarnation)
    session = FakeSession()
    return _Node(spec, session), session


@pytest.fixture
def node():
    return _node()


def _heard_a2(session) -> Plan:
    """a2's odometry of period 10 (at 3 m, flying -x at 1 m/s) and its plan of period 9."""
    keys = Keys("r1")
    session.deliver(keys.of("a2", "odom"), encode(_odom("a2", 10, (3.0, 0.2, 1.0), (-1.0, 0, 0))))
    plan = Plan("a2", 9, 0.9, 0, tuple((3.0 - 0.1 * l, 0.2, 1.0) for l in range(11)))
    session.deliver(keys.of("a2", "plan"), encode(plan))
    return plan


def _odom(agent, k, position, velocity, dt=0.1):
    return Odometry(agent, k, k * dt, 0, (*position, *velocity))


def test_fresh_neighbour_comes_with_its_plan(node):
    n, session = node
    plan = _heard_a2(session)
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
    n, session = _node({"sim.real_time_factor": 0}, run="r2")
    keys = Keys("r2")
    session.deliver(keys.of("a2", "odom"), encode(_odom("a2", 10, (3.0, 0.2, 1.0), (-1.0, 0, 0))))
    for k in (9, 10):  # a2 was faster and has already planned period 10
        rows = tuple((3.0 - 0.1 * (k + l), 0.2, 1.0) for l in range(11))
        session.deliver(keys.of("a2", "plan"), encode(Plan("a2", k, 0.1 * k, 0, rows)))
    obs, stale = n.observe(_odom("a1", 10, (-3.0, -0.2, 1.0), (1.0, 0, 0)))
    assert stale == () and obs.neighbours[0].plan.step == 9


def test_a_neighbour_never_heard_is_at_rest_at_its_start_and_stale(node):
    n, _ = node
    obs, stale = n.observe(_odom("a1", 3, (-3.0, -0.2, 1.0), (1.0, 0, 0)))
    (neighbour,) = obs.neighbours
    a2 = n.scenario.agents[1]
    assert stale == ("a2",) and neighbour.plan is None
    np.testing.assert_allclose(neighbour.position, a2.start)  # not extrapolated: age unknown
    np.testing.assert_allclose(neighbour.velocity, 0.0)
    assert neighbour.yaw == pytest.approx(a2.start_yaw)
    assert n.report.stale_periods["a2"] == 1
    n.observe(_odom("a1", 4, (-2.9, -0.2, 1.0), (1.0, 0, 0)))
    assert n.report.stale_periods["a2"] == 2  # counted per period


def test_a_neighbours_odometry_of_a_later_period_is_not_used(node):
    n, session = node
    keys = Keys("r1")
    for k, x in ((10, 3.0), (11, 2.9)):
        session.deliver(keys.of("a2", "odom"), encode(_odom("a2", k, (x, 0.2, 1.0), (-1.0, 0, 0))))
    plan = Plan("a2", 9, 0.9, 0, tuple((3.0 - 0.1 * l, 0.2, 1.0) for l in range(11)))
    session.deliver(keys.of("a2", "plan"), encode(plan))
    obs, stale = n.observe(_odom("a1", 10, (-3.0, -0.2, 1.0), (1.0, 0, 0)))
    assert stale == ()
    np.testing.assert_allclose(obs.neighbours[0].position, [3.0, 0.2, 1.0])


def test_plans_are_due_from_period_1_and_stale_when_old(node):
    n, session = node
    keys = Keys("r1")
    odom = lambda k: _odom("a2", k, (3.0, 0.2, 1.0), (0.0, 0, 0))  # noqa: E731
    session.deliver(keys.of("a2", "odom"), encode(odom(0)))
    # Period 0: nobody has planned yet, so a neighbour without a plan is not stale.
    assert n.observe(_odom("a1", 0, (-3.0, -0.2, 1.0), (1.0, 0, 0)))[1] == ()
    session.deliver(keys.of("a2", "odom"), encode(odom(1)))
    assert n.observe(_odom("a1", 1, (-3.0, -0.2, 1.0), (1.0, 0, 0)))[1] == ("a2",)
    # A plan of period 1, then fresh odometry of period 6: the plan is 0.5 s old (> 0.35 s).
    rows = tuple((3.0, 0.2, 1.0) for _ in range(11))
    session.deliver(keys.of("a2", "plan"), encode(Plan("a2", 1, 0.1, 0, rows)))
    assert n.observe(_odom("a1", 2, (-3.0, -0.2, 1.0), (1.0, 0, 0)))[1] == ()
    session.deliver(keys.of("a2", "odom"), encode(odom(6)))
    obs, stale = n.observe(_odom("a1", 6, (-3.0, -0.2, 1.0), (1.0, 0, 0)))
    assert stale == ("a2",) and obs.neighbours[0].plan is None


def test_a_paced_node_uses_a_neighbours_plan_of_this_period_and_the_decentralized_none():
    keys = Keys("r1")
    plan_rows = lambda k: tuple((3.0 - 0.1 * (k + l), 0.2, 1.0) for l in range(11))  # noqa: E731
    for setting, expected in (("distributed", 10), ("decentralized", None)):
        n, session = _node({"sim.real_time_factor": 1.0, "prediction.setting": setting})
        session.deliver(keys.of("a2", "odom"), encode(_odom("a2", 10, (3.0, 0.2, 1.0), (-1, 0, 0))))
        for k in (9, 10):  # a2 has already planned period 10: paced mode takes the newest
            session.deliver(keys.of("a2", "plan"), encode(Plan("a2", k, 0.1 * k, 0, plan_rows(k))))
        obs, stale = n.observe(_odom("a1", 10, (-3.0, -0.2, 1.0), (1.0, 0, 0)))
        plan = obs.neighbours[0].plan
        assert stale == ()
        assert (None if plan is None else plan.step) == expected


def test_planning_ahead_extrapolates_the_neighbours_and_names_the_later_period(node):
    n, session = node
    _heard_a2(session)
    obs, stale = n.observe(_odom("a1", 10, (-3.0, -0.2, 1.0), (1.0, 0, 0)), ahead=2)
    assert obs.step == 12 and stale == ()
    # Its odometry is of this period (age 0): moved on at -1 m/s for the two periods ahead.
    np.testing.assert_allclose(obs.neighbours[0].position, [3.0 - 0.2, 0.2, 1.0])


def test_the_command_message_carries_the_plan_its_feedback_and_the_brake_flag():
    from riskmpc.runtime.node import _command
    from riskmpc.types import SolveStatus

    T, n_u, n_x = 3, 2, 4
    states = np.arange((T + 1) * n_x, dtype=float).reshape(T + 1, n_x)
    inputs = np.arange(T * n_u, dtype=float).reshape(T, n_u) / 10
    gains = np.arange(T * n_u * n_x, dtype=float).reshape(T, n_u, n_x) / 100
    result = SimpleNamespace(
        command=inputs[0], inputs=inputs, states=states, gains=gains, status=SolveStatus.OK
    )
    c = _command("a1", 7, 0.7, result)
    assert (c.agent, c.seq, c.stamp, c.brake) == ("a1", 7, 0.7, False)
    assert c.sent_ns > 0
    np.testing.assert_array_equal(c.command, inputs[0])
    np.testing.assert_array_equal(c.inputs, inputs)
    np.testing.assert_array_equal(c.states, states[:T])  # one state per input row
    np.testing.assert_array_equal(c.gains, gains.reshape(T, n_u * n_x))  # row-major rows
    # The world plays row l with its feedback: u_l + K_l (x - x_l).
    x = states[1] + 1.0
    np.testing.assert_allclose(c.input_for(8, x), inputs[1] + gains[1] @ np.ones(n_x))
    # The model's braking law (no gains) is a brake the world applies itself; a braking QP's
    # plan (with gains) and a plan without gains that is not a brake are played as planned.
    for status, with_gains, brake in (
        (SolveStatus.FALLBACK_BRAKE, False, True),
        (SolveStatus.FALLBACK_BRAKE, True, False),
        (SolveStatus.OK, False, False),
    ):
        r = SimpleNamespace(**{**vars(result), "status": status})
        r.gains = gains if with_gains else None
        c = _command("a1", 7, 0.7, r)
        assert c.brake is brake
        assert len(c.states) == len(c.gains) == (T if with_gains else 0)


def test_the_session_config_is_a_loopback_peer_without_multicast_and_with_fast_retries():
    require("zenoh")
    from riskmpc.runtime.transport import session_config

    config = session_config("tcp/127.0.0.1:7447", ["tcp/127.0.0.1:7448"], 4096)
    expected = {
        "mode": "peer",
        "listen/endpoints": ["tcp/127.0.0.1:7447"],
        "connect/endpoints": ["tcp/127.0.0.1:7448"],
        "connect/timeout_ms": 30000,
        "connect/exit_on_failure": False,
        "connect/retry": {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2},
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": True,
        # Zenoh's own link cap: 16 x the riskmpc message cap (oversized ones reach us, counted).
        "transport/link/rx/max_message_size": 16 * 4096,
    }
    for key, value in expected.items():
        assert json.loads(config.get_json(key)) == value, key


def test_free_ports_are_distinct_and_bindable():
    from riskmpc.runtime.transport import free_ports

    ports = free_ports(5)
    assert len(set(ports)) == 5 and all(1024 <= p <= 65535 for p in ports)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", ports[0]))  # still free


def test_the_outbox_publishes_on_each_agents_key_once_per_key_and_counts_its_mirror():
    from riskmpc.runtime.transport import Outbox

    session, mirrored = FakeSession(), []
    declared = []
    declare = session.declare_publisher
    session.declare_publisher = lambda key, **options: (
        declared.append((key, options.get("express"))) or declare(key)
    )

    def mirror(topic, message):
        mirrored.append((topic, message.agent))
        return topic == "odom"  # the plan has no ROS 2 form here

    out = Outbox(session, Keys("r1"), mirror)
    for k in range(3):
        out.put("odom", Odometry("a1", k, 0.1 * k, 0, (0.0,) * 6))
    out.put("odom", Odometry("a2", 0, 0.0, 0, (0.0,) * 6))
    out.put("plan", Plan("a1", 0, 0.0, 0, ((0.0, 0.0, 0.0),)))
    assert declared == [("riskmpc/r1/a1/odom", True), ("riskmpc/r1/a2/odom", True),
                        ("riskmpc/r1/a1/plan", True)]  # fmt: skip
    assert [key for key, _ in session.sent] == ["riskmpc/r1/a1/odom"] * 3 + [
        "riskmpc/r1/a2/odom",
        "riskmpc/r1/a1/plan",
    ]
    assert decode(session.sent[2][1], Odometry, 4096).seq == 2
    assert {t: s.sent for t, s in out.stats.items()} == {"odom": 4, "plan": 1, "ros2_odom": 4}
    assert len(mirrored) == 5
    plain = Outbox(FakeSession(), Keys("r1"))
    plain.put("odom", Odometry("a1", 0, 0.0, 0, (0.0,) * 6))
    assert set(plain.stats) == {"odom"}


def test_topic_stats_as_a_dict_are_a_copy():
    from riskmpc.runtime.transport import TopicStats

    stats = TopicStats(sent=3, received=2, dropped_fault=1, dropped_bad={"malformed": 4})
    stats.latency_ms.append(1.5)
    d = stats.as_dict()
    assert d == {"sent": 3, "received": 2, "dropped_fault": 1, "dropped_bad": {"malformed": 4},
                 "latency_ms": [1.5]}  # fmt: skip
    d["dropped_bad"]["malformed"] = 0
    d["latency_ms"].append(9.0)
    assert stats.dropped_bad == {"malformed": 4} and stats.latency_ms == [1.5]


def test_the_inbox_keeps_its_newest_messages_and_waits_for_a_condition():
    session, keys = FakeSession(), Keys("r1")
    inbox = Inbox(session, keys, "odom", Odometry, max_bytes=4096, keep=3)
    assert inbox.latest("a1") is None and inbox.seen("a1") == -1
    for k in range(5):
        session.deliver(keys.of("a1", "odom"), encode(Odometry("a1", k, 0.1 * k, 0, (0.0,) * 6)))
    assert inbox.latest("a1").seq == 4 and inbox.seen("a1") == 4
    assert inbox.latest("a1", max_seq=2).seq == 2
    assert inbox.latest("a1", max_seq=1) is None  # only the newest 3 are kept
    message, visible_ns = inbox.latest_arrival("a1")
    assert message.seq == 4 and 0 < visible_ns <= time.time_ns()
    # Latency: receive - send wall time [ms]; these were stamped as sent at 0 ns.
    assert len(inbox.stats.latency_ms) == 5 and min(inbox.stats.latency_ms) > 1e9
    assert inbox.wait(lambda: inbox.latest("a1").seq == 4, 5.0)  # true at once
    began = time.monotonic()
    assert not inbox.wait(lambda: inbox.latest("a1").seq == 5, 0.05)
    assert time.monotonic() - began >= 0.05
    # An arrival on another thread wakes the waiter.
    later = threading.Timer(
        0.05,
        lambda: session.deliver(
            keys.of("a1", "odom"), encode(Odometry("a1", 5, 0.5, 0, (0.0,) * 6))
        ),
    )
    later.start()
    assert inbox.wait(lambda: inbox.latest("a1").seq == 5, 30.0)
    later.join()


def test_an_injected_delay_hides_a_message_until_it_is_due():
    session, keys = FakeSession(), Keys("r1")
    inbox = Inbox(session, keys, "odom", Odometry, 4096, delay_s=0.05)
    sent = time.time_ns()
    session.deliver(keys.of("a1", "odom"), encode(Odometry("a1", 0, 0.0, 0, (0.0,) * 6)))
    assert inbox.latest("a1") is None or time.time_ns() - sent >= 50_000_000
    assert inbox.wait(lambda: inbox.latest("a1") is not None, 30.0)
    assert time.time_ns() - sent >= 50_000_000
    _, visible_ns = inbox.latest_arrival("a1")
    assert visible_ns - sent >= 50_000_000


def test_a_paced_node_with_a_long_dead_time_plans_for_a_later_period_and_says_so():
    # rtf 2: odometry sent 40 ms of wall time ago is 0.08 s of plant time old; twice that
    # plus the compute time is more than the 0.1 s period, so after its first 10 periods (the
    # samples the dead time needs) the agent plans 2 or more periods ahead.
    n, session = _node({"sim.real_time_factor": 2.0})
    keys = Keys("r1")
    for k in range(12):
        session.deliver(keys.of("a2", "odom"), encode(_odom("a2", k, (3.0, 0.2, 1.0), (0, 0, 0))))
        rows = tuple((3.0, 0.2, 1.0) for _ in range(11))
        session.deliver(keys.of("a2", "plan"), encode(Plan("a2", k, 0.1 * k, 0, rows)))
        mine = Odometry("a1", k, 0.1 * k, time.time_ns() - 40_000_000, (-3.0, -0.2, 1.0, 0, 0, 0))
        before = len(session.sent)
        report = n.step(mine)
        sent = {key.rsplit("/", 1)[1]: payload for key, payload in session.sent[before:]}
        plan, command = decode(sent["plan"], Plan, 1 << 20), decode(sent["cmd"], Command, 1 << 20)
        m = n.dead_time.periods
        assert plan.seq == command.seq == k + m == n.commanded_period
        assert plan.stamp == pytest.approx(0.1 * (k + m)) == command.stamp
        assert report.agent_id == "a1" and report.step.plan.step == k + m
        assert decode(sent["heartbeat"], Heartbeat, 4096).seq == k  # the odometry's period
        if k < 9:
            assert m == 0
        else:
            assert m >= 2
    final = n.close_report()
    assert final.steps == 12 and final.dead_time_periods >= 2
    assert final.largest_dead_time_s >= 0.16
    assert final.topics["cmd"]["sent"] == final.topics["plan"]["sent"] == 12
    assert final.topics["plan"]["received"] == 12 and final.topics["odom"]["received"] == 12


def test_a_node_drops_odometry_of_another_width_and_never_its_own_to_a_drop_fault():
    n, session = _node(faults=Faults(drop=0.99))
    keys = Keys("r1")
    session.deliver(keys.of("a1", "odom"), encode(Odometry("a1", 0, 0.0, 0, (0.0,) * 7)))
    assert n.odom.stats.dropped_bad == {"wrong_shape": 1}
    for k in range(20):
        for agent in ("a1", "a2"):
            session.deliver(keys.of(agent, "odom"), encode(_odom(agent, k, (0, 0, 1), (0, 0, 0))))
    # Its own odometry is the robot's onboard estimate: never lost. The neighbour's is.
    assert n.odom.latest("a1").seq == 19
    assert n.odom.stats.dropped_fault >= 15 and n.odom.stats.received <= 25


def test_the_drop_faults_of_each_agent_and_incarnation_are_their_own_reproducible_streams():
    from riskmpc.runtime.node import _fault_rngs

    scenario = load_scenario(CROSSING, FAST)
    draws = {
        (agent, life): [rng.random(8) for rng in _fault_rngs(scenario, agent, life)]
        for agent in ("a1", "a2")
        for life in (0, 1)
    }
    again = [rng.random(8) for rng in _fault_rngs(scenario, "a1", 0)]
    np.testing.assert_array_equal(np.array(again), np.array(draws[("a1", 0)]))
    flat = [tuple(d) for streams in draws.values() for d in streams]
    assert len(set(flat)) == len(flat) == 8  # odometry and plans, 2 agents, 2 incarnations


def test_a_paced_node_plans_for_its_own_period_without_dead_time_or_compensation():
    """Fresh odometry (sent now): the dead time is the compute time, well under a period, so
    the node plans for the odometry's period; and with `delay_compensation` off it does so
    even when the odometry is old."""
    for settings, age_ns in (({}, 0), ({"runtime.delay_compensation": False}, 80_000_000)):
        n, session = _node({"sim.real_time_factor": 1.0, **settings})
        for k in range(12):
            mine = Odometry("a1", k, 0.1 * k, time.time_ns() - age_ns, (-3.0, -0.2, 1.0, 0, 0, 0))
            report = n.step(mine)
            assert n.dead_time.periods == 0 and report.step.plan.step == k
        assert n.close_report().dead_time_periods == 0


def test_the_node_report_names_its_process_and_counts_what_it_heard():
    n, session = _node(incarnation=2)
    keys = Keys("r1")
    session.deliver(keys.of("a2", "heartbeat"), encode(Heartbeat("a2", 0, 0.0, 0, 0, True)))
    n.heartbeat(0, 0.0)
    final = n.close_report()
    assert (final.agent_id, final.pid, final.incarnation) == ("a1", os.getpid(), 2)
    assert final.topics["heartbeat"]["received"] == 1 and final.topics["heartbeat"]["sent"] == 1
    beat = decode(session.sent[-1][1], Heartbeat, 4096)
    assert beat.ready and beat.incarnation == 2  # it has heard every neighbour


def _barrier_node(settings=None):
    return _node({"sim.real_time_factor": 0, "runtime.barrier_timeout_s": 0.05, **(settings or {})})


def test_the_barrier_waits_for_the_neighbours_odometry_and_the_plans_due_from_them():
    keys = Keys("r1")
    rows = tuple((3.0, 0.2, 1.0) for _ in range(11))
    mine = _odom("a1", 10, (-3.0, -0.2, 1.0), (0, 0, 0))

    def neighbour(session, odom_seq, plan_seq, commanded=True):
        odom = Odometry("a2", odom_seq, 0.1 * odom_seq, 0, (3.0, 0.2, 1.0, 0, 0, 0), commanded)
        session.deliver(keys.of("a2", "odom"), encode(odom))
        if plan_seq is not None:
            plan = Plan("a2", plan_seq, 0.1 * plan_seq, 0, rows)
            session.deliver(keys.of("a2", "plan"), encode(plan))

    # (odometry's period, plan's period, a2 commanded, first step, setting) -> times out?
    cases = [
        ((10, 9, True, False, "distributed"), False),  # all there
        ((1, None, True, False, "distributed"), True),  # period 1: the plan of period 0 is due
        ((9, 9, True, False, "distributed"), True),  # a2's odometry of period 10 missing
        ((10, 8, True, False, "distributed"), True),  # its plan of period 9 missing
        ((10, 8, True, True, "distributed"), False),  # a late joiner waits for odometry only
        ((10, 8, False, False, "distributed"), False),  # a2 had no command: no plan is due
        ((10, None, True, False, "decentralized"), False),  # no plans at all
    ]
    for (odom_seq, plan_seq, commanded, first, setting), times_out in cases:
        n, session = _barrier_node({"prediction.setting": setting})
        neighbour(session, odom_seq, plan_seq, commanded)
        k = max(odom_seq, 10) if odom_seq != 1 else 1
        n.wait_for_barrier(_odom("a1", k, (-3.0, -0.2, 1.0), (0, 0, 0)), first=first)
        assert n.report.barrier_timeouts == int(times_out), (odom_seq, plan_seq, first, setting)
    # Period 0: no plan exists yet.
    n, session = _barrier_node()
    neighbour(session, 0, None)
    n.wait_for_barrier(_odom("a1", 0, (-3.0, -0.2, 1.0), (0, 0, 0)), first=False)
    n.wait_for_barrier(mine, first=False)  # and period 10 without a2's odometry: a timeout
    assert n.report.barrier_timeouts == 1
    n.wait_for_barrier(mine, first=False)  # counted per period
    assert n.report.barrier_timeouts == 2


def test_a_node_waiting_for_its_first_odometry_sends_heartbeats_and_gives_up_when_told():
    n, session = _barrier_node()
    stop = threading.Event()
    threading.Timer(0.5, stop.set).start()
    assert n.next_odometry(-1, stop) is None
    beats = [decode(payload, Heartbeat, 4096) for key, payload in session.sent]
    assert len(beats) >= 2  # one per 0.2 s of waiting
    assert {(b.seq, b.stamp, b.ready) for b in beats} == {(0, 0.0, False)}  # a2 not heard yet


def test_a_node_whose_world_falls_silent_stops_after_the_barrier_timeout_and_a_second():
    for last in (0, 5):
        n, session = _barrier_node()  # barrier timeout 0.05 s: silent for 1.05 s ends it
        keys = Keys("r1")
        session.deliver(keys.of("a1", "odom"), encode(_odom("a1", last, (0, 0, 1), (0, 0, 0))))
        began = time.monotonic()
        assert n.next_odometry(last, threading.Event()) is None
        assert time.monotonic() - began >= 1.05
        assert session.sent == []  # no heartbeats once it has stepped
        session.deliver(keys.of("a1", "odom"), encode(_odom("a1", last + 1, (0, 0, 1), (0, 0, 0))))
        assert n.next_odometry(last, threading.Event()).seq == last + 1


def test_inbox_drops_by_its_own_reproducible_stream_and_counts_a_dropped_message_as_come():
    keys = Keys("r1")

    def decisions(rng, n=64):
        session = FakeSession()
        inbox = Inbox(session, keys, "odom", Odometry, 4096, drop=0.5, rng=rng)
        kept = []
        for k in range(n):
            session.deliver(
                keys.of("a2", "odom"), encode(Odometry("a2", k, 0.1 * k, 0, (0.0,) * 6))
            )
            kept.append(inbox.stats.received)
        return kept

    # Without a generator of its own an inbox draws from a fixed seed: the same decisions
    # every time; a given generator is the one used.
    assert decisions(None) == decisions(None)
    assert decisions(np.random.default_rng(5)) == decisions(np.random.default_rng(5))
    assert decisions(np.random.default_rng(5)) != decisions(np.random.default_rng(6))
    assert decisions(np.random.default_rng(0)) == decisions(None)
    # Everything of a2's dropped: what it sent still counts as come, from its first message on.
    session = FakeSession()
    inbox = Inbox(
        session, keys, "odom", Odometry, 4096, drop=0.999999, rng=np.random.default_rng(1)
    )
    assert inbox.seen("a2") == -1
    session.deliver(keys.of("a2", "odom"), encode(Odometry("a2", 0, 0.0, 0, (0.0,) * 6)))
    assert inbox.latest("a2") is None and inbox.seen("a2") == 0 and inbox.seen("a3") == -1
    for k in (3, 2):
        session.deliver(keys.of("a2", "odom"), encode(Odometry("a2", k, 0.1 * k, 0, (0.0,) * 6)))
    assert inbox.seen("a2") == 3 and inbox.stats.dropped_fault == 3


def test_inbox_hands_each_message_it_keeps_to_its_listener_and_measures_its_latency_in_ms():
    session, keys, heard = FakeSession(), Keys("r1"), []
    inbox = Inbox(session, keys, "odom", Odometry, 4096, listener=heard.append)
    sent = time.time_ns() - 2_000_000_000  # sent 2 s ago
    message = Odometry("a1", 0, 0.0, sent, (0.0,) * 6)
    session.deliver(keys.of("a1", "odom"), encode(message))
    session.deliver(keys.of("a2", "odom"), encode(message))  # a sender mismatch: not kept
    assert heard == [message]
    (latency,) = inbox.stats.latency_ms
    assert 2000.0 <= latency < 3000.0


class FakeMirror:
    """Stands in for the ROS 2 mirror of a process (riskmpc.ros2.mirror): records its use."""

    def __init__(self, *args) -> None:
        self.args = args
        self.published: list[tuple[str, object]] = []
        self.taken: list[tuple] = []
        self.odom_in = {"received": 3, "forwarded": 2, "malformed": 1}

    def publish(self, topic: str, message) -> bool:
        self.published.append((topic, message))
        return topic == "odom"  # the mirror has a ROS 2 form of odometry only, here

    def take_odometry(self, agent, commanded, forward) -> None:
        self.taken.append((agent, commanded, forward))


def _ros2_node(monkeypatch, odom_from_ros2: bool):
    mirrors: list[FakeMirror] = []

    def mirror_for(*args):
        mirrors.append(FakeMirror(*args))
        return mirrors[-1]

    monkeypatch.setattr(node_module, "mirror_for", mirror_for)
    scenario = load_scenario(CROSSING, {**FAST, "runtime.ros2": True})
    spec = _spec(scenario, odom_from_ros2=odom_from_ros2)
    session = FakeSession()
    node = _Node(spec, session)
    (mirror,) = mirrors
    assert mirror.args == (session, scenario, node.dynamics, "a1")
    return node, session, mirror


def test_a_node_takes_its_own_odometry_from_ros2_only_when_asked_and_only_with_the_mirror(
    monkeypatch,
):
    scenario = load_scenario(CROSSING, FAST)
    spec = _spec(scenario, odom_from_ros2=True)
    with pytest.raises(ValueError) as refused:
        _Node(spec, FakeSession())
    assert str(refused.value) == "odom_from_ros2 needs runtime.ros2 (riskmpc agent --ros2)"
    _, _, mirror = _ros2_node(monkeypatch, odom_from_ros2=False)
    assert mirror.taken == []
    node, session, mirror = _ros2_node(monkeypatch, odom_from_ros2=True)
    ((agent, commanded, forward),) = mirror.taken
    assert agent == "a1"
    # Period k's odometry says "commanded" when the command of period k-1 went out.
    node.commanded_period = 4
    assert [commanded(k) for k in (4, 5, 6)] == [False, True, False]
    # What ROS 2 sent goes out as the agent's odometry on the run's keys, and to the mirror.
    odom = _odom("a1", 5, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    forward(odom)
    ((key, payload),) = session.sent
    assert key == Keys("r1").of("a1", "odom") and decode(payload, Odometry, 4096) == odom
    assert mirror.published == [("odom", odom)]
    report = node.close_report()
    assert report.topics["odom"]["sent"] == report.topics["ros2_odom"]["sent"] == 1
    # The report keeps what the mirror counted at the end, as a copy.
    assert report.odom_in == {"received": 3, "forwarded": 2, "malformed": 1}
    mirror.odom_in["received"] += 1
    assert report.odom_in["received"] == 3


def test_a_node_without_ros2_reports_no_ros2_odometry():
    node, _ = _node()
    assert node.ros2 is None and node.close_report().odom_in == {}


def test_an_agent_run_on_its_own_ends_on_sigterm_and_restores_the_handler(bus, monkeypatch):
    scenario = load_scenario(CROSSING, FAST)
    spec = _spec(scenario)

    def before(*_):
        raise AssertionError("the agent's own handler should have been called")

    previous = signal.signal(signal.SIGTERM, before)
    try:
        # No world: the agent waits for its odometry until SIGTERM (its handler called as
        # the signal would, without signalling the test's process).
        timer = threading.Timer(0.5, lambda: signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None))
        timer.start()
        began = time.monotonic()
        report = node_module.run_standalone(spec)
        timer.join()
        assert time.monotonic() - began >= 0.5
        assert signal.getsignal(signal.SIGTERM) is before
        assert (report.agent_id, report.steps, report.pid) == ("a1", 0, os.getpid())
        assert bus.put_count["heartbeat"] >= 1  # it announced itself while it waited
        # Interrupted after its report (Ctrl-C at the end): the report; before it: an error.
        sent = node_module.NodeReport("a1", 1, 0, steps=7)

        def interrupted(spec, sink, stop, report=None):
            if report is not None:
                sink.send(report)
            raise KeyboardInterrupt

        monkeypatch.setattr(node_module, "node_main", lambda *a: interrupted(*a, report=sent))
        assert node_module.run_standalone(spec) is sent
        monkeypatch.setattr(node_module, "node_main", interrupted)
        with pytest.raises(RuntimeError, match="agent a1 stopped before it could report"):
            node_module.run_standalone(spec)
        assert signal.getsignal(signal.SIGTERM) is before
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_neighbour_not_heard_yet_is_seen_at_rest_at_its_start_with_its_start_heading():
    scenario = load_scenario(CROSSING, {**FAST, "model.kind": "quadrotor"})
    a1, a2 = scenario.agents
    scenario = scenario.model_copy(
        update={"agents": [a1, a2.model_copy(update={"start_yaw": 0.5})]}
    )
    spec = _spec(scenario)
    node = _Node(spec, FakeSession())
    state = (*a1.start, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    obs, stale = node.observe(Odometry("a1", 0, 0.0, 0, state))
    (neighbour,) = obs.neighbours
    assert stale == ("a2",)  # nothing heard of it
    np.testing.assert_allclose(neighbour.position, a2.start, atol=1e-12)
    np.testing.assert_allclose(neighbour.velocity, 0.0, atol=1e-12)
    assert neighbour.yaw == pytest.approx(0.5, abs=1e-12)


def test_a_nodes_drop_faults_follow_its_own_seeded_streams_for_odometry_and_plans():
    keys = Keys("r1")

    def kept(incarnation):
        """Which of a2's odometry and plans of periods 0-59 a node of a1 keeps."""
        n, session = _node(faults=Faults(drop=0.5), incarnation=incarnation)
        odometry, plans = [], []
        for k in range(60):
            session.deliver(keys.of("a2", "odom"), encode(_odom("a2", k, (0, 0, 1), (0, 0, 0))))
            plan = Plan("a2", k, 0.1 * k, 0, tuple((0.0, 0.0, 1.0) for _ in range(11)))
            session.deliver(keys.of("a2", "plan"), encode(plan))
            odometry.append(n.odom.latest("a2") is not None and n.odom.latest("a2").seq == k)
            plans.append(n.plans.latest("a2") is not None and n.plans.latest("a2").seq == k)
        return odometry, plans

    first, again, restarted = kept(0), kept(0), kept(1)
    assert first == again  # the same run's same process drops the same messages
    assert 10 <= sum(first[0]) <= 50 and 10 <= sum(first[1]) <= 50  # about half of each
    assert first[0] != first[1]  # odometry and plans draw from streams of their own
    assert restarted[0] != first[0] and restarted[1] != first[1]  # a restart draws anew
