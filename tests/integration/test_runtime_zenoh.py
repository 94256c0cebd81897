"""The multi-process runtime over Zenoh, end to end: one world process and one per agent.

Every run is the double-integrator crossing with a short horizon, so each takes seconds.
"""

from __future__ import annotations

import ipaddress
import json
import os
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

from conftest import COMPARABLE_CROSSING, far_crossing, orphans_after_killing, require  # noqa: E402

require("zenoh")
msgspec = require("msgspec")
psutil = require("psutil")

from riskmpc.cli import app  # noqa: E402
from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.runtime.faults import Faults  # noqa: E402
from riskmpc.runtime.launch import run_zenoh  # noqa: E402
from riskmpc.runtime.transport import free_ports, open_session, session_config  # noqa: E402
from riskmpc.types import ExitStatus  # noqa: E402
from riskmpc.wire.messages import Command, Odometry, Plan, encode  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = dict(COMPARABLE_CROSSING)
FAST_SET = [f"--set={k}={v}" for k, v in FAST.items()]
STATE = ["px", "py", "pz", "vx", "vy", "vz"]


def _cli(*args: str) -> None:
    result = CliRunner().invoke(app, ["run", str(CROSSING), *FAST_SET, "--no-progress", *args])
    assert result.exit_code == 0, result.output


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory):
    out = tmp_path_factory.mktemp("lockstep")
    _cli("--out", str(out))
    return pd.read_parquet(out / "steps.parquet")


def test_barrier_mode_reproduces_lockstep_across_processes(lockstep, tmp_path):
    _cli("--out", str(tmp_path), "--runtime", "zenoh", "--set", "sim.real_time_factor=0")
    zenoh_steps = pd.read_parquet(tmp_path / "steps.parquet")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["exit_status"] == "goal_reached"
    assert len(zenoh_steps) == len(lockstep)
    np.testing.assert_allclose(zenoh_steps[STATE], lockstep[STATE], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        zenoh_steps[["ax", "ay", "az"]].dropna(), lockstep[["ax", "ay", "az"]].dropna(), atol=1e-9
    )
    runtime = summary["runtime"]
    processes = runtime["processes"]
    pids = {processes["launcher"], processes["world"]}
    for agent_pids in processes["agents"].values():
        pids.update(agent_pids)
    assert len(pids) >= 4 and os.getpid() == processes["launcher"]  # launcher, world, a1, a2
    for agent in runtime["agents"].values():
        assert agent["exit_codes"] == [0]
        assert agent["steps"] == len(lockstep) // 2 - 1  # every period stepped in its process
        assert agent["stale_neighbour_periods"] == {next(iter(agent["stale_neighbour_periods"])): 0}
    assert runtime["topics"]["cmd"]["received"] == runtime["topics"]["cmd"]["sent"]


def test_the_world_process_runs_the_physics_plant_as_lockstep_does(tmp_path):
    """The world owns whichever plant `sim.plant` names: MuJoCo here, barrier = lockstep."""
    require("mujoco")
    physics = ["--set=sim.plant=mujoco", "--set=mpc.horizon=8", "--set=risk.n_samples=5"]
    physics += ["--set=sim.t_final=1.5", "--set=mpc.time_budget_s=10", "--no-progress"]
    runs = {}
    for name, extra in (("lockstep", []), ("zenoh", ["--runtime", "zenoh"])):
        out = tmp_path / name
        args = ["run", str(CROSSING), *physics, "--out", str(out), *extra]
        result = CliRunner().invoke(app, [*args, "--set", "sim.real_time_factor=0"])
        assert result.exit_code == 0, result.output
        runs[name] = (
            pd.read_parquet(out / "steps.parquet"),
            json.loads((out / "summary.json").read_text()),
        )
    (steps, summary), (zsteps, zsummary) = runs["lockstep"], runs["zenoh"]
    assert len(steps) == len(zsteps) == 2 * 16
    np.testing.assert_allclose(zsteps[STATE], steps[STATE], rtol=0, atol=1e-9)
    assert zsummary["plant"]["kind"] == summary["plant"]["kind"] == "mujoco"
    assert zsummary["plant"]["contacts"] == summary["plant"]["contacts"]
    assert zsummary["runtime"]["runtime"] == "zenoh"


def _listening(pids: set[int]) -> list[tuple[int, str, str]]:
    """(pid, kind, address) of every listening TCP and bound UDP socket of these processes."""
    found = []
    for pid in pids:
        try:
            connections = psutil.Process(pid).net_connections(kind="inet")
        except psutil.Error:
            continue
        for c in connections:
            if c.type == 2 or c.status == psutil.CONN_LISTEN:  # SOCK_DGRAM or listening TCP
                found.append((pid, "udp" if c.type == 2 else "tcp", c.laddr.ip))
    return found


def _rogue(endpoint: str, prefix: str, stop: threading.Event) -> None:
    """A peer on the run's keys that publishes only bad messages until `stop`."""
    big = b"\x00" * 70_000  # over the 64 KiB message cap, under Zenoh's link cap
    nan_cmd = msgspec.msgpack.encode(
        {
            "type": "cmd",
            "agent": "a1",
            "seq": 1,
            "stamp": 0.0,
            "sent_ns": 0,
            "command": [float("nan")] * 3,
        }
    )
    bad = {
        f"{prefix}/a1/odom": [
            b"\xc1garbage",
            big,
            encode(Plan("a1", 1, 0.1, 0, ((0.0, 0.0, 0.0),))),
            encode(Odometry("a1", 1, 0.1, 0, (0.0,) * 7)),  # the model has 6 states
        ],
        f"{prefix}/a2/plan": [encode(Odometry("a2", 1, 0.1, 0, (0.0,) * 6)), b"[]"],
        f"{prefix}/a1/cmd": [
            encode(Command("a2", 1, 0.1, 0, (9.0, 9.0, 9.0))),
            encode(Command("a1", 1, 0.1, 0, (9.0, 9.0))),  # the model has 3 inputs
            nan_cmd,
            # A plan of 5-entry states and 15-entry gains: the model has 6 states, 3 x 6 gains.
            encode(
                Command("a1", 1, 0.1, 0, (0.0,) * 3, ((0.0,) * 3,), ((0.0,) * 5,), ((0.0,) * 15,))
            ),
        ],
    }
    listen = f"tcp/127.0.0.1:{free_ports(1)[0]}"
    with open_session(session_config(listen, [endpoint], 65536)) as session:
        publishers = {key: session.declare_publisher(key) for key in bad}
        while not stop.wait(0.05):
            for key, payloads in bad.items():
                for payload in payloads:
                    publishers[key].put(payload)


@pytest.fixture(scope="module")
def attacked_run():
    """A barrier run with a rogue peer, while the listening sockets are sampled."""
    scenario = load_scenario(CROSSING, {**FAST, "sim.real_time_factor": 0})
    stop, threads, sockets = threading.Event(), [], []

    def sample() -> None:
        while not stop.wait(0.2):
            children = {p.pid for p in psutil.Process().children(recursive=True)}
            sockets.extend(_listening(children))

    def on_start(endpoint: str, prefix: str) -> None:
        threads.append(threading.Thread(target=_rogue, args=(endpoint, prefix, stop)))
        threads.append(threading.Thread(target=sample))
        for t in threads:
            t.start()

    try:
        run = run_zenoh(scenario, on_start=on_start)
    finally:
        stop.set()
        for t in threads:
            t.join(10)
    return run, sockets


def test_every_process_listens_on_loopback_only(attacked_run):
    run, sockets = attacked_run
    tcp_pids = {pid for pid, kind, _ in sockets if kind == "tcp"}
    expected = {
        run.runtime["processes"]["world"],
        *(p[0] for p in run.runtime["processes"]["agents"].values()),
    }
    assert expected <= tcp_pids  # each process was seen listening
    outside = [s for s in sockets if not ipaddress.ip_address(s[2]).is_loopback]
    assert outside == []


def test_bad_messages_are_dropped_counted_and_change_nothing(attacked_run, lockstep):
    run, _ = attacked_run
    topics = run.runtime["topics"]
    assert topics["odom"]["dropped_bad"].get("malformed", 0) > 0
    assert topics["odom"]["dropped_bad"].get("oversized", 0) > 0
    assert topics["plan"]["dropped_bad"].get("malformed", 0) > 0
    assert topics["cmd"]["dropped_bad"].get("sender_mismatch", 0) > 0
    assert topics["cmd"]["dropped_bad"].get("malformed", 0) > 0
    assert topics["cmd"]["dropped_bad"].get("wrong_shape", 0) > 0
    assert topics["cmd"]["dropped_bad"].get("wrong_plan_shape", 0) > 0
    assert topics["odom"]["dropped_bad"].get("wrong_shape", 0) > 0
    assert run.rollout.exit_status is ExitStatus.GOAL_REACHED
    assert all(a["exit_codes"] == [0] for a in run.runtime["agents"].values())
    for agent in ("a1", "a2"):
        ours = run.rollout.state_array(agent)[:, :6]
        theirs = lockstep[lockstep.agent == agent][STATE].to_numpy()
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


def test_sigkilled_agent_ends_neither_the_world_nor_the_run(tmp_path):
    _cli(
        "--out",
        str(tmp_path),
        "--runtime",
        "zenoh",
        "--set",
        "sim.real_time_factor=0",
        "--set",
        "sim.t_final=4.0",
        "--fault",
        "kill:a2@1.0",
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    runtime = summary["runtime"]
    assert summary["exit_status"] == "time_limit" and not summary["collision"]
    (applied,) = runtime["faults"]["applied"]
    assert applied["kind"] == "kill" and applied["killed"] and applied["applied_at_s"] >= 1.0
    assert runtime["agents"]["a2"]["exit_codes"] == [-9]
    assert runtime["agents"]["a1"]["exit_codes"] == [0]
    periods = len(steps) // 2 - 1
    assert runtime["agents"]["a1"]["steps"] == periods  # the survivor stepped every period
    assert runtime["agents"]["a1"]["stale_neighbour_periods"]["a2"] > 0
    killed_at = round(applied["applied_at_s"] / 0.1)
    # The kill lands at a wall-clock instant: a2's command for that period may or may not
    # have left before it, so the world held the last command for one period more or not.
    assert periods - killed_at - 1 <= runtime["agents"]["a2"]["hold_periods"] <= periods - killed_at
    a2 = steps[steps.agent == "a2"]
    assert (a2["status"].iloc[killed_at + 2 : -1] == "missing").all()
    # Without its controller the robot brakes to rest and stays there (position hold).
    assert np.linalg.norm(a2[["vx", "vy", "vz"]].iloc[-1]) < 0.05
    moved = np.linalg.norm(a2[["px", "py", "pz"]].iloc[-1] - a2[["px", "py", "pz"]].iloc[-6])
    assert moved < 0.05


def test_paced_clock_counts_every_command_late_under_a_long_delay():
    # 150 ms each way (odometry out, command back) > the 100 ms period: without compensation
    # no deadline can be met.
    settings = {**FAST, "sim.real_time_factor": 1.0, "sim.t_final": 1.5}
    scenario = load_scenario(CROSSING, {**settings, "runtime.delay_compensation": False})
    run = run_zenoh(scenario, Faults(delay_s=0.15))
    periods = len(run.rollout.times) - 1
    for agent in run.runtime["agents"].values():
        assert agent["commands_received"] > 0
        assert agent["late_commands"] == agent["commands_received"]
        assert agent["deadline_misses"] == periods
        assert agent["worst_lateness_s"] >= 0.2 - 0.01
    assert run.runtime["clock"] == "paced"
    assert run.runtime["faults"]["delay_s"] == 0.15


def test_dead_time_compensation_brings_commands_in_before_their_period():
    """The same 150 ms each way, compensated: once the dead time has been measured (ten
    periods), each command is computed for the period it will act in (m = 3 ahead, the cap),
    and from then on the deadlines are met."""
    scenario = load_scenario(CROSSING, {**FAST, "sim.real_time_factor": 1.0, "sim.t_final": 3.0})
    run = run_zenoh(scenario, Faults(delay_s=0.15))
    periods = len(run.rollout.times) - 1
    for agent in run.runtime["agents"].values():
        m = agent["dead_time_periods"]
        assert m == 3 and agent["largest_dead_time_s"] >= 0.3
        assert agent["commands_received"] >= periods - m - 2
        # Late while measuring, then m periods without a command (the jump ahead), then none.
        assert 10 <= agent["deadline_misses"] <= 10 + m + 2 < periods


def test_an_agent_started_on_its_own_joins_the_run_and_reproduces_lockstep(lockstep):
    """`riskmpc agent` (as on a second machine) connects to the world's endpoint by itself."""
    port = free_ports(1)[0]
    settings = {"sim.real_time_factor": 0, "runtime.world_port": port}
    scenario = load_scenario(CROSSING, {**FAST, **settings, "runtime.run_name": "remote-test"})
    command = [sys.executable, "-m", "riskmpc.cli", "agent", str(CROSSING), "--id", "a2"]
    command += ["--connect", f"tcp/127.0.0.1:{port}", "--run", "remote-test"]
    command += [f"--set={k}={v}" for k, v in FAST.items()]
    command += ["--set=sim.real_time_factor=0"]
    agents = []
    try:
        run = run_zenoh(
            scenario,
            remote=("a2",),
            on_start=lambda *_: agents.append(
                subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            ),
        )
    finally:
        for p in agents:
            p.send_signal(signal.SIGTERM)
    out, err = agents[0].communicate(timeout=30)
    assert agents[0].returncode == 0, err
    assert json.loads(out)["steps"] == len(run.rollout.times) - 1
    assert run.rollout.exit_status is ExitStatus.GOAL_REACHED
    assert run.runtime["agents"]["a2"]["remote"] and run.rollout.steps["a2"] == []
    for agent in ("a1", "a2"):
        ours = run.rollout.state_array(agent)[:, :6]
        theirs = lockstep[lockstep.agent == agent][STATE].to_numpy()
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("args", "text"),
    [
        (["--fault", "kill:a2@1.0"], "only with --runtime zenoh"),
        (["--runtime", "zenoh", "--fault", "kill:a9@1.0"], "unknown agent"),
        (["--runtime", "zenoh", "--fault", "drop:2"], "[0, 1)"),
        (["--runtime", "zenoh", "--remote", "a2"], "runtime.run_name and runtime.world_port"),
    ],
)
def test_cli_rejects_bad_runtime_flags_before_starting_anything(args, text, tmp_path):
    result = CliRunner().invoke(app, ["run", str(CROSSING), "--out", str(tmp_path), *args])
    assert result.exit_code == 2
    assert text in result.output
    assert not (tmp_path / "summary.json").exists()


def test_barrier_mode_with_16_agents_equals_lockstep(tmp_path):
    """Sixteen agent processes and the world over Zenoh fly the circle as the lockstep loop."""
    import yaml

    from riskmpc.generators import circle_scenario, scenario_yaml

    data = circle_scenario(16, radius=4.0, seed=1)
    scenario = tmp_path / "circle16.yaml"
    scenario.write_text(scenario_yaml(data))
    assert yaml.safe_load(scenario.read_text()) == data
    runs = {}
    for name, extra in (("lockstep", []), ("zenoh", ["--runtime", "zenoh"])):
        out = tmp_path / name
        args = [str(scenario), "--out", str(out), "--no-progress", *FAST_SET, *extra]
        args += ["--set", "sim.t_final=2.0", "--set", "sim.real_time_factor=0"]
        # Seventeen processes starting on two cores: the default 60 s for them to come up was
        # once not enough in CI (the barrier waits only when it has to; the run is the same).
        args += ["--set", "runtime.barrier_timeout_s=300"]
        result = CliRunner().invoke(app, ["run", *args])
        assert result.exit_code == 0, result.output
        runs[name] = pd.read_parquet(out / "steps.parquet")
    assert runs["zenoh"]["agent"].nunique() == 16
    assert len(runs["zenoh"]) == len(runs["lockstep"])
    np.testing.assert_allclose(runs["zenoh"][STATE], runs["lockstep"][STATE], rtol=0, atol=1e-9)


def _far_zenoh_run(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """`riskmpc run --runtime zenoh` of a crossing that lasts until its time limit (2 min)."""
    far = far_crossing(tmp_path, 150.0)  # goals 300 m apart
    out = tmp_path / "run"
    command = [sys.executable, "-m", "riskmpc.cli", "run", str(far)]
    command += ["--runtime", "zenoh", "--out", str(out), "--no-progress"]
    command += ["--set", "sim.t_final=120", "--set", "model.kind=double_integrator"]
    proc = subprocess.Popen(
        command,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    return proc, out


def _journal_segments(out: Path, count: int, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 90
    while len(list((out / "journal").glob("steps-*.parquet"))) < count:
        assert proc.poll() is None, "the run ended before the signal"
        assert time.monotonic() < deadline, f"no {count} journal segments within 90 s"
        time.sleep(0.1)


def test_the_world_and_the_agents_die_with_a_launcher_killed_alone_and_recover_reads_it(
    tmp_path,
):
    """SIGKILL of `riskmpc run --runtime zenoh` only (not its process group), mid-run on the
    paced clock: the world and agent processes exit within seconds instead of flying on, and
    `riskmpc recover` writes the run up to the launcher's last journal segment."""
    import contextlib

    proc, out = _far_zenoh_run(tmp_path)
    try:
        _journal_segments(out, 2, proc)
        alive = orphans_after_killing(proc, children=3, cpu_s=1.5)  # the world and both agents
        assert not alive, f"orphans still running: {[c.pid for c in alive]}"
        assert not (out / "summary.json").exists()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    done = CliRunner().invoke(app, ["recover", str(out)])
    assert done.exit_code == 0, done.output
    rows = pd.read_parquet(out / "steps.parquet")
    periods = rows.groupby("agent")["step"].agg(["min", "max", "count"])
    assert (periods["min"] == 0).all() and periods["max"].nunique() == 1
    assert (periods["count"] == periods["max"] + 1).all()  # every period up to the last
    assert rows["status"].isin(["ok", "fallback_shifted", "fallback_brake"]).mean() > 0.9
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == "killed" and "zenoh" in summary["command"]


def test_a_run_whose_world_process_is_killed_says_so_and_keeps_its_journal(tmp_path):
    """SIGKILL of the world process mid-run: the launcher ends with a one-line error that
    points to `riskmpc recover`, which writes the run up to then from the journal."""
    proc, out = _far_zenoh_run(tmp_path)
    try:
        _journal_segments(out, 2, proc)
        spawned = [
            c for c in psutil.Process(proc.pid).children() if "spawn_main" in " ".join(c.cmdline())
        ]
        world = min(spawned, key=lambda c: c.create_time())  # started before the agents
        world.kill()
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    message = " ".join(err.split())
    assert proc.returncode == 2 and "Traceback" not in err
    assert "world process ended without a result" in message
    assert f"riskmpc recover {out}" in message
    done = CliRunner().invoke(app, ["recover", str(out)])
    assert done.exit_code == 0, done.output
    assert pd.read_parquet(out / "steps.parquet")["step"].max() >= 1


def test_a_zenoh_run_stopped_by_sigterm_is_saved_up_to_then(tmp_path):
    """SIGTERM of the launcher: the world ends the run after its current period, and every
    record is written as after any other end (exit status "interrupted", exit code 130)."""
    proc, out = _far_zenoh_run(tmp_path)
    try:
        _journal_segments(out, 1, proc)
    finally:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "stopped by SIGINT or SIGTERM" in " ".join(err.split()) and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == "interrupted" and summary["runtime"]["runtime"] == "zenoh"
    assert all(a["reports_complete"] for a in summary["runtime"]["agents"].values())
    rows = pd.read_parquet(out / "steps.parquet")
    assert rows.groupby("agent")["step"].max().nunique() == 1
    assert (out / "flight.mcap").is_file() and not (out / "journal").exists()
