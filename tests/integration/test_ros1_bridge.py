"""`riskmpc ros1-bridge` against its own rosmaster: a zenoh run mirrored onto ROS 1, and back.

The ROS side of each test (`ros1_probe.py`) runs under the ROS interpreter (.venv-ros, Debian's
rospy), which pytest's interpreter is not; the bridge is started from pytest's interpreter as a
user would, and re-executes itself there. Without ROS 1 the tests are skipped with the reason
(and fail under CI, where `make test` installs it).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xmlrpc.client
from pathlib import Path

import numpy as np
import pytest

from conftest import require  # noqa: E402

require("zenoh")
psutil = require("psutil")
from scipy.spatial.transform import Rotation  # noqa: E402

from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.dynamics import Quadrotor  # noqa: E402
from riskmpc.ros1.env import PYTHON_ENV, default_ros_venv, setup_hint  # noqa: E402
from riskmpc.runtime.launch import run_zenoh  # noqa: E402
from riskmpc.runtime.transport import free_ports  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CROSSING = ROOT / "scenarios" / "crossing.yaml"
PROBE = Path(__file__).with_name("ros1_probe.py")
DT = 0.1
INPUTS = ",".join(Quadrotor.input_names)
TIMEOUT_S = 90.0


def _under_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false")


@pytest.fixture(scope="module")
def ros_python() -> str:
    """The interpreter that imports rospy (skip, or fail under CI, when there is none)."""
    named = os.environ.get(PYTHON_ENV)
    python = Path(named) if named else default_ros_venv() / "bin" / "python"
    why, imports = None, [python, "-c", "import rospy, nav_msgs.msg"]
    if not python.is_file():
        why = f"no ROS interpreter at {python}"
    elif subprocess.run(imports, capture_output=True).returncode:
        why = f"{python} cannot import rospy"
    elif subprocess.run(["which", "rosmaster"], capture_output=True).returncode:
        why = "rosmaster is not installed"
    if why is None:
        return str(python)
    reason = f"ROS 1 not installed ({why}); `make test` as root installs it: {setup_hint()}"
    if _under_ci():
        pytest.fail(f"CI is set but {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture
def ros_env(ros_python, tmp_path):
    """A rosmaster of its own on a free loopback port; the environment that points at it."""
    port = free_ports(1)[0]
    uri = f"http://127.0.0.1:{port}"
    env = {**os.environ, "ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1", "ROS_HOME": str(tmp_path)}
    env.pop("ROS_HOSTNAME", None)
    master = subprocess.Popen(
        ["rosmaster", "--core", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            try:
                xmlrpc.client.ServerProxy(uri).getPid("/test")
                break
            except OSError:
                assert master.poll() is None, "rosmaster exited"
                assert time.monotonic() < deadline, "rosmaster did not come up"
                time.sleep(0.1)
        yield env
    finally:
        master.terminate()
        try:
            master.wait(10)
        except subprocess.TimeoutExpired:
            master.kill()
            master.wait(10)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "riskmpc.cli", *args]


def _start(command: list[str], env: dict[str, str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs
    )


def _stop(process: subprocess.Popen) -> tuple[str, str]:
    """SIGTERM, then what it printed (killed if it does not exit in time)."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    try:
        return process.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.communicate(timeout=10)


def _quadrotor_odometry(x: np.ndarray) -> dict[str, np.ndarray]:
    """nav_msgs/Odometry of a quadrotor state, from SciPy (pose in world, twist in body)."""
    phi, theta, psi = x[6:9]
    rotation = Rotation.from_euler("ZXY", [psi, phi, theta])
    return {
        "position": x[:3],
        "orientation": rotation.as_quat(),
        "linear": rotation.inv().apply(x[3:6]),
        "angular": x[9:12],
    }


def _assert_odometry(record: dict, expected: dict[str, np.ndarray]) -> None:
    np.testing.assert_allclose(record["position"], expected["position"], rtol=0, atol=1e-9)
    q, q_expected = np.asarray(record["orientation"]), expected["orientation"]
    sign = 1.0 if q @ q_expected >= 0 else -1.0  # q and -q are the same attitude
    np.testing.assert_allclose(sign * q, q_expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(record["linear"], expected["linear"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(record["angular"], expected["angular"], rtol=0, atol=1e-9)


def _listening_addresses(pid: int) -> list[str]:
    connections = psutil.Process(pid).net_connections(kind="inet")
    return [c.laddr.ip for c in connections if c.type == 2 or c.status == psutil.CONN_LISTEN]


def test_bridge_mirrors_each_agents_odometry_plan_and_command(ros_python, ros_env):
    """A barrier run (a1 in the launcher, a2 a separate `riskmpc agent`) seen through ROS 1."""
    port, run_name = free_ports(1)[0], "ros-mirror"
    # The world waits for a2 (started once the bridge is up) up to the barrier timeout.
    settings = {"sim.real_time_factor": 0, "sim.t_final": 3.0, "runtime.barrier_timeout_s": 180}
    sets = [f"--set={k}={v}" for k, v in settings.items()]
    scenario = load_scenario(
        CROSSING, {**settings, "runtime.world_port": port, "runtime.run_name": run_name}
    )
    world = f"tcp/127.0.0.1:{port}"
    probe = _start([ros_python, str(PROBE), "listen", "a1,a2"], ros_env, stdin=subprocess.PIPE)
    started: dict[str, subprocess.Popen] = {}

    def on_start(endpoint: str, prefix: str) -> None:
        assert endpoint == world and prefix == f"riskmpc/{run_name}"
        bridge = _cli("ros1-bridge", str(CROSSING), "--run", run_name, "--connect", world, *sets)
        started["bridge"] = _start(bridge, ros_env)
        # The probe hears the bridge's publishers, which it declares after its Zenoh
        # subscribers: only now may a2 start, and with it the world's first period.
        if probe.stdout.readline().strip() != "connected":
            _, err = _stop(started["bridge"])
            raise AssertionError(f"the probe never heard the bridge; the bridge said: {err}")
        agent = _cli("agent", str(CROSSING), "--id", "a2", "--connect", world, "--run", run_name)
        started["agent"] = _start([*agent, *sets], ros_env)

    try:
        run = run_zenoh(scenario, remote=("a2",), on_start=on_start)
        out, err = probe.communicate("stop\n", timeout=TIMEOUT_S)
        assert probe.returncode == 0, err
        listening = _listening_addresses(started["bridge"].pid)
    finally:
        if probe.poll() is None:
            _stop(probe)
        stopped = {name: _stop(p) for name, p in started.items()}
    bridge_out, bridge_err = stopped["bridge"]
    assert started["bridge"].returncode == 0, bridge_err
    assert "ready" in bridge_err
    report = json.loads(bridge_out)
    assert all(t["dropped_bad"] == {} for t in report["zenoh"].values())
    assert listening and all(ip == "127.0.0.1" for ip in listening)

    records = json.loads(out)
    periods = len(run.rollout.times) - 1
    assert periods == 30  # t_final 3 s at dt 0.1 s
    for agent in ("a1", "a2"):
        states = run.rollout.state_array(agent)
        odom, plans, commands = (records[agent][t] for t in ("odom", "plan", "cmd"))
        seen = [round(r["stamp"] / DT) for r in odom]
        # The world publishes periods 0..29; a lost message is possible, a gap of many is not.
        assert len(set(seen)) >= periods // 2 and seen == sorted(seen)
        for record, k in zip(odom, seen, strict=True):
            assert (record["frame"], record["child"]) == ("world", agent)
            assert record["stamp"] == pytest.approx(run.rollout.times[k], abs=1e-9)
            _assert_odometry(record, _quadrotor_odometry(states[k]))
        assert len(plans) >= periods // 2
        for plan in plans:
            k = round(plan["stamp"] / DT)
            assert plan["frame"] == "world" and plan["frames"] == ["world"]
            assert len(plan["positions"]) == scenario.mpc.horizon + 1
            np.testing.assert_allclose(plan["stamps"], k * DT + DT * np.arange(21), atol=1e-9)
            np.testing.assert_allclose(plan["orientations"], [[0, 0, 0, 1]] * 21, atol=0)
            # A plan starts at the robot's state of its period (z(k|k) = the odometry).
            np.testing.assert_allclose(plan["positions"][0], states[k, :3], rtol=0, atol=1e-9)
        assert len(commands) >= periods // 2
        assert all(c["dims"] == [{"label": INPUTS, "size": 4, "stride": 4}] for c in commands)
    # a1 stepped in the launcher, so its plans and commands are on record: the same numbers.
    steps = {s.plan.step: s for s in run.rollout.steps["a1"]}
    for plan in records["a1"]["plan"]:
        recorded = steps[round(plan["stamp"] / DT)].plan.positions
        np.testing.assert_allclose(plan["positions"], recorded, rtol=0, atol=1e-9)
    commands = [np.asarray(s.result.command) for _, s in sorted(steps.items())]
    order = []
    for c in records["a1"]["cmd"]:
        (match,) = [k for k, u in enumerate(commands) if np.allclose(u, c["data"], atol=1e-9)]
        order.append(match)
    assert order == sorted(order)


def _drive_rows(start: np.ndarray, n: int) -> dict[str, list]:
    """n periods of a quadrotor flying +x at 0.4 m/s, yawed 0.3 rad and rolled 0.05 rad."""
    rotation = Rotation.from_euler("ZXY", [0.3, 0.05, 0.0])
    velocity = np.array([0.4, 0.0, 0.0])
    rows = {"position": [], "orientation": [], "linear": [], "angular": []}
    for k in range(n):
        rows["position"].append((start + velocity * k * DT).tolist())
        rows["orientation"].append(rotation.as_quat().tolist())
        rows["linear"].append(rotation.inv().apply(velocity).tolist())
        rows["angular"].append([0.01, -0.02, 0.03])
    return rows


def test_an_agent_is_driven_by_odometry_published_on_ros(ros_python, ros_env):
    """No world: a1's odometry comes from ROS through the bridge; its plan and command return."""
    port, run_name, periods = free_ports(1)[0], "ros-drive", 5
    endpoint = f"tcp/127.0.0.1:{port}"
    start = np.array([-6.0, -0.2, 1.0])
    rows = _drive_rows(start, 400)
    bridge = _cli("ros1-bridge", str(CROSSING), "--run", run_name, "--listen", endpoint)
    started = {"bridge": _start([*bridge, "--odom-from-ros", "a1"], ros_env)}
    try:
        agent = _cli("agent", str(CROSSING), "--id", "a1", "--connect", endpoint, "--run", run_name)
        # Planned from the odometry itself, not from a state predicted past a dead time.
        agent.append("--set=runtime.delay_compensation=false")
        started["agent"] = _start(agent, ros_env)
        probe = [ros_python, str(PROBE), "drive", "a1", str(DT), str(periods), json.dumps(rows)]
        driven = subprocess.run(
            probe, env=ros_env, capture_output=True, text=True, timeout=2 * TIMEOUT_S
        )
        listening = _listening_addresses(started["bridge"].pid)
        (master,) = [p for p in psutil.Process().children() if "rosmaster" in " ".join(p.cmdline())]
        listening += _listening_addresses(master.pid)
    finally:
        stopped = {name: _stop(p) for name, p in started.items()}
    assert started["bridge"].returncode == 0, stopped["bridge"][1]
    assert started["agent"].returncode == 0, stopped["agent"][1]
    assert listening and all(ip == "127.0.0.1" for ip in listening)
    lines = driven.stdout.splitlines()
    assert driven.returncode == 0 and lines[0] == "connected", driven.stderr
    records = json.loads(lines[-1])
    published = {p["k"]: p for p in records["published"]}
    mine = records["a1"]
    planned = {round(p["stamp"] / DT) for p in mine["plan"]}
    assert len(planned) >= periods and len(mine["cmd"]) >= periods
    for plan in mine["plan"]:
        k = round(plan["stamp"] / DT)
        # The agent planned from the position ROS gave it for that period.
        np.testing.assert_allclose(plan["positions"][0], published[k]["position"], atol=1e-9)
    dynamics = Quadrotor()
    for command in mine["cmd"]:
        assert command["dims"] == [{"label": INPUTS, "size": 4, "stride": 4}]
        u = np.asarray(command["data"])
        assert np.all(u >= dynamics.u_lb - 1e-9) and np.all(u <= dynamics.u_ub + 1e-9)
    # The bridge also mirrors the odometry it fed in: ROS -> state -> ROS gives it back.
    assert mine["odom"]
    for record in mine["odom"]:
        k = round(record["stamp"] / DT)
        expected = {key: np.asarray(published[k][key]) for key in _drive_rows(start, 1)}
        _assert_odometry(record, expected)
    report = json.loads(stopped["bridge"][0])
    assert report["odom_in_forwarded"] == report["odom_in_received"] > 0
    assert report["odom_in_dropped"] == {}
    assert json.loads(stopped["agent"][0])["steps"] >= periods
