"""ROS 2 over rmw_zenoh, end to end, with no ROS 2 installed: what a ROS 2 node would receive.

A plain Zenoh peer stands in for a ROS 2 node on rmw_zenoh: it subscribes to the data key
expressions and the liveliness tokens, and decodes every payload with rosbags' CDR
deserializer (an implementation independent of how riskmpc builds the messages).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import COMPARABLE_CROSSING, require

require("zenoh")
require("rosbags")
require("xxhash")

import zenoh  # noqa: E402

from riskmpc.cli import app  # noqa: E402
from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.generators import circle_scenario, scenario_yaml  # noqa: E402
from riskmpc.ros2.messages import TYPES, Ros2Messages, typestore  # noqa: E402
from riskmpc.ros2.rmw_zenoh import Attachment, gid_of, topic_key  # noqa: E402
from riskmpc.runner import make_dynamics  # noqa: E402
from riskmpc.runtime.launch import run_zenoh  # noqa: E402
from riskmpc.runtime.transport import free_ports, session_config  # noqa: E402
from riskmpc.wire.messages import Odometry  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = {
    **COMPARABLE_CROSSING,
    "sim.real_time_factor": 0,
    "sim.t_final": 2.0,
}
STATE = ["px", "py", "pz", "vx", "vy", "vz"]
TIMEOUT_S = 60.0


class _Ros2Listener:
    """A Zenoh peer that records what a ROS 2 node would see: samples and liveliness tokens."""

    def __init__(self, endpoint: str) -> None:
        port = free_ports(1)[0]
        self.session = zenoh.open(session_config(f"tcp/127.0.0.1:{port}", [endpoint], 1 << 20))
        self.samples: list[tuple[str, bytes, bytes | None]] = []
        self.tokens: set[str] = set()
        self._lock = threading.Lock()

        def on_sample(sample) -> None:
            attachment = None if sample.attachment is None else sample.attachment.to_bytes()
            with self._lock:
                self.samples.append((str(sample.key_expr), sample.payload.to_bytes(), attachment))

        def on_token(sample) -> None:
            with self._lock:
                self.tokens.add(str(sample.key_expr))

        self._subscribers = [
            self.session.declare_subscriber("*/riskmpc/**", on_sample),
            self.session.declare_subscriber("*/tf/**", on_sample),
            self.session.liveliness().declare_subscriber("@ros2_lv/**", on_token, history=True),
        ]

    def close(self) -> None:
        self.session.close()


def _six_agents(tmp_path: Path) -> Path:
    path = tmp_path / "circle6.yaml"
    path.write_text(scenario_yaml(circle_scenario(6, radius=4.0, seed=2)))
    return path


@pytest.fixture(scope="module")
def six_agent_runs(tmp_path_factory):
    """The same 6-agent barrier run without and with runtime.ros2, the latter overheard."""
    tmp = tmp_path_factory.mktemp("ros2")
    scenario_path = _six_agents(tmp)
    runs, listeners = {}, []

    def attach(endpoint: str, prefix: str) -> None:
        listeners.append(_Ros2Listener(endpoint))

    for ros2 in (False, True):
        scenario = load_scenario(scenario_path, {**FAST, "runtime.ros2": ros2})
        runs[ros2] = run_zenoh(scenario, on_start=attach if ros2 else None)
    (listener,) = listeners
    time.sleep(0.5)  # the last samples in flight
    listener.close()
    return runs, listener


def test_a_run_with_ros2_is_the_same_run_as_without(six_agent_runs):
    runs, _ = six_agent_runs
    plain, mirrored = runs[False].rollout, runs[True].rollout
    assert len(mirrored.states) == 6
    for agent in plain.states:
        np.testing.assert_array_equal(mirrored.states[agent], plain.states[agent])
        commands = [s.result.command for s in plain.steps[agent]]
        np.testing.assert_array_equal([s.result.command for s in mirrored.steps[agent]], commands)
    topics = runs[True].runtime["topics"]
    assert topics["ros2_odom"]["sent"] == topics["odom"]["sent"]
    assert topics["ros2_plan"]["sent"] == topics["plan"]["sent"] > 0
    assert "ros2_odom" not in runs[False].runtime["topics"]
    assert runs[True].runtime["ros2"]["nodes"][0] == "/riskmpc/world"
    assert runs[False].runtime["ros2"] is None


def _period(msg: object, dt: float) -> int:
    """The period k of a message's header stamp t_k = k dt."""
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return round((stamp.sec * 10**9 + stamp.nanosec) / (dt * 1e9))


def _decoded(listener: _Ros2Listener, kind: str, agent: str) -> list[tuple[object, Attachment]]:
    key = topic_key(0, f"/riskmpc/{agent}/{kind}", TYPES[kind])
    return [
        (typestore().deserialize_cdr(payload, TYPES[kind]), Attachment.decode(attachment))
        for k, payload, attachment in listener.samples
        if k == key
    ]


def test_what_ros2_receives_decodes_to_the_runs_states_to_the_last_bit(six_agent_runs):
    runs, listener = six_agent_runs
    run = runs[True]
    rollout, dt = run.rollout, run.scenario.mpc.dt
    periods = len(rollout.times)
    for agent, states in rollout.states.items():
        odoms = _decoded(listener, "odom", agent)
        # The listener joins once the processes are up, and may miss the first periods; then
        # it hears most (Zenoh drops samples under congestion by default, more on a loaded
        # machine; the final state is not published: no one steps on it).
        heard = sorted({_period(msg, dt) for msg, _ in odoms})
        assert set(heard) <= set(range(periods - 1)) and len(heard) >= periods // 4
        for msg, _ in odoms:
            k = _period(msg, dt)
            p, v = msg.pose.pose.position, msg.twist.twist.linear
            assert (p.x, p.y, p.z, v.x, v.y, v.z) == tuple(map(float, states[k]))
            assert msg.child_frame_id == agent and msg.header.frame_id == "world"
        steps = {s.plan.step: s for s in rollout.steps[agent]}
        plans = _decoded(listener, "plan", agent)
        assert len(plans) >= periods // 4
        for msg, _ in plans:
            k = _period(msg, dt)
            got = [(q.pose.position.x, q.pose.position.y, q.pose.position.z) for q in msg.poses]
            assert got == [tuple(map(float, row)) for row in steps[k].plan.positions]
        for msg, _ in _decoded(listener, "cmd", agent):
            assert msg.data.tolist() in [s.result.command.tolist() for s in steps.values()]
    assert any(
        key.startswith("0/tf/tf2_msgs::msg::dds_::TFMessage_/") for key, *_ in listener.samples
    )


def test_every_sample_has_an_attachment_from_a_declared_publisher(six_agent_runs):
    runs, listener = six_agent_runs
    publishers = {t for t in listener.tokens if "/MP/" in t}
    gids = {gid_of(t): t for t in publishers}
    by_gid: dict[bytes, list[int]] = {}
    for key, _, raw in listener.samples:
        assert raw is not None, f"{key}: rmw_zenoh subscribers drop samples without attachment"
        attachment = Attachment.decode(raw)
        token = gids[attachment.gid]  # the GID is that of the publisher's own token
        # Its token names the same topic, type and hash as the key expression.
        domain, *topic, type_name, type_hash = key.split("/")
        parts = token.split("/")
        assert parts[9:12] == ["%" + "%".join(topic), type_name, type_hash] and domain == "0"
        assert abs(attachment.source_timestamp_ns - time.time_ns()) < 600e9
        by_gid.setdefault(attachment.gid, []).append(attachment.sequence_number)
    for numbers in by_gid.values():  # a publisher's sequence numbers rise (gaps: drops)
        assert all(b > a for a, b in zip(numbers, numbers[1:], strict=False))
    # They count the publisher's puts from 1, whatever the listener missed (Zenoh drops samples
    # under congestion, so how many arrive depends on the machine's load). An agent puts one
    # plan per period, so the plan of period k is its (k + 1)-th; the world puts each period's
    # odometry at least once (again while it waits for the agents' commands).
    dt, last_odom = runs[True].scenario.mpc.dt, 0
    for agent in runs[True].rollout.states:
        plans, odoms = _decoded(listener, "plan", agent), _decoded(listener, "odom", agent)
        assert plans and all(a.sequence_number == _period(m, dt) + 1 for m, a in plans)
        assert odoms and all(a.sequence_number >= _period(m, dt) + 1 for m, a in odoms)
        last_odom += odoms[-1][1].sequence_number
    assert last_odom <= runs[True].runtime["topics"]["ros2_odom"]["sent"]
    nodes = sorted(t.split("/")[-1] for t in listener.tokens if "/NN/" in t)
    assert nodes == sorted(["world", *(f"a{i}" for i in range(1, 7))])
    assert all(t.split("/")[6:8] == ["%", "%riskmpc"] for t in listener.tokens)


def test_export_writes_a_rosbag2_that_reads_back_as_the_steps(tmp_path):
    run_dir = tmp_path / "run"
    args = ["run", str(CROSSING), "--out", str(run_dir), "--no-progress"]
    args += [f"--set={k}={v}" for k, v in FAST.items()]
    assert CliRunner().invoke(app, args).exit_code == 0
    bag = tmp_path / "bag"
    result = CliRunner().invoke(app, ["export", str(run_dir), "--rosbag2", str(bag)])
    assert result.exit_code == 0, result.output
    assert "plans from flight.mcap" in result.output
    import yaml
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    steps = pd.read_parquet(run_dir / "steps.parquet")
    got: dict[str, list] = {}
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["storage_identifier"] == "mcap" and metadata["relative_file_paths"] == [
        "bag.mcap"
    ]
    # What Foxglove and ros2 bag play's MCAP plugin look for: ros2msg schemas, CDR messages.
    with open(bag / "bag.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    with Reader(bag) as reader:
        for connection in reader.connections:
            assert connection.digest == typestore().hash_rihs01(connection.msgtype)
        for connection, stamp, raw in reader.messages():
            msg = typestore().deserialize_cdr(raw, connection.msgtype)
            got.setdefault(connection.topic, []).append((stamp, msg))
    for agent, rows in steps.groupby("agent"):
        odoms = got[f"/riskmpc/{agent}/odom"]
        assert len(odoms) == len(rows)
        for (stamp, msg), row in zip(odoms, rows.itertuples(), strict=True):
            p, v = msg.pose.pose.position, msg.twist.twist.linear
            assert (p.x, p.y, p.z, v.x, v.y, v.z) == tuple(getattr(row, c) for c in STATE)
            assert stamp == round(row.time_s * 1e9)
        taken = rows[rows["status"] != "final"]
        commands = [m.data.tolist() for _, m in got[f"/riskmpc/{agent}/cmd"]]
        assert commands == taken[["ax", "ay", "az"]].to_numpy().tolist()
        assert len(got[f"/riskmpc/{agent}/plan"]) == len(taken)
    markers = got["/riskmpc/markers"][0][1].markers
    assert [m.ns for m in markers] == ["robots", "robots"]
    assert [m.scale.x for m in markers] == [a.shape_size[0] for a in load_scenario(CROSSING).agents]
    assert len(got["/tf"]) == steps["step"].nunique()
    again = CliRunner().invoke(app, ["export", str(run_dir), "--rosbag2", str(bag)])
    assert again.exit_code == 2 and "exists" in again.output
    missing = CliRunner().invoke(app, ["export", str(tmp_path), "--rosbag2", str(tmp_path / "b")])
    assert missing.exit_code == 2 and "not a run directory" in missing.output
    assert not (tmp_path / "b").exists()


def test_an_agent_steps_on_odometry_published_by_a_ros2_node(tmp_path):
    """No world: a ROS 2 node's nav_msgs/Odometry on /riskmpc/a1/odom_in drives agent a1."""
    port, run_name, dt = free_ports(1)[0], "ros2-drive", 0.1
    endpoint = f"tcp/127.0.0.1:{port}"
    command = [sys.executable, "-m", "riskmpc.cli", "agent", str(CROSSING), "--id", "a1"]
    command += ["--run", run_name, "--connect", f"tcp/127.0.0.1:{free_ports(1)[0]}"]
    command += ["--listen", endpoint, "--odom-from-ros2", "--set=runtime.delay_compensation=false"]
    agent = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    scenario = load_scenario(CROSSING)
    ros = Ros2Messages(scenario, make_dynamics(scenario.model))
    plans: list[object] = []
    start = np.array(scenario.agents[0].start)
    sent = {}
    try:
        listener_port = free_ports(1)[0]
        config = session_config(f"tcp/127.0.0.1:{listener_port}", [endpoint], 1 << 20)
        with zenoh.open(config) as session:
            plan_key = topic_key(0, "/riskmpc/a1/plan", TYPES["plan"])
            session.declare_subscriber(
                plan_key, lambda s: plans.append(ros.deserialize(s.payload.to_bytes(), "plan"))
            )
            odom_in = topic_key(0, "/riskmpc/a1/odom_in", TYPES["odom_in"])
            publisher = session.declare_publisher(odom_in)
            gid, bad_sent = bytes(16), False
            attachment = Attachment(10**6, 0, gid)
            deadline = time.monotonic() + TIMEOUT_S
            k = 0
            while (
                len({round(p.header.stamp.sec + 1e-9 * p.header.stamp.nanosec, 6) for p in plans})
                < 5
            ):
                assert time.monotonic() < deadline, (
                    agent.stderr.read() if agent.poll() else "no plans"
                )
                position = start + np.array([0.05, 0.0, 0.0]) * k
                sent[k] = position
                data = ros.serialize(ros.odometry(_odom(position, k, dt)))
                publisher.put(data, attachment=Attachment(k + 1, time.time_ns(), gid).encode())
                if plans and not bad_sent:  # it listens: one undecodable, one unattached sample
                    publisher.put(b"\x00\x01\x00\x00garbage", attachment=attachment.encode())
                    publisher.put(data)
                    bad_sent = True
                k += 1
                time.sleep(0.2)
    finally:
        if agent.poll() is None:
            agent.send_signal(signal.SIGTERM)
        out, err = agent.communicate(timeout=TIMEOUT_S)
    assert agent.returncode == 0, err
    for plan in plans:
        k = _period(plan, dt)
        first = plan.poses[0].pose.position
        # It planned from the position the ROS 2 node gave it for that period.
        np.testing.assert_allclose([first.x, first.y, first.z], sent[k], atol=1e-9)
    report = json.loads(out)
    assert report["odom_in"]["malformed"] == 1 and report["odom_in"]["no_attachment"] == 1
    taken = report["odom_in"]
    assert taken["received"] == taken["forwarded"] + 2 and 5 <= taken["forwarded"] <= len(sent)
    assert report["steps"] >= 5


def _odom(position: np.ndarray, k: int, dt: float) -> Odometry:
    state = np.zeros(12)
    state[:3] = position
    return Odometry("a1", k, k * dt, 0, tuple(state))
