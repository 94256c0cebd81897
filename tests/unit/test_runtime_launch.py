"""The launcher of `--runtime zenoh` (runtime/launch.py), with its processes on threads.

`ThreadContext` stands in for the `spawn` context: each "process" runs its entry point on a
thread of the test's process with its own copy of its pipe's end, as a spawned child has, and
the stand-in bus (tests/stand_in_bus.py) as its Zenoh session. A SIGKILLed process is dead at
once: its thread is muted on the bus and its pipe cut off, as the kernel would do, and the thread
ends when it next looks at its stop event. So `run_zenoh` is checked end to end (the records it
collects, its faults, its hooks, its errors) in seconds; tests/integration/test_runtime_zenoh.py
runs real processes.
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
import re
import signal
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import COMPARABLE_CROSSING, require  # noqa: E402

require("msgspec")

from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.runtime import launch  # noqa: E402
from riskmpc.runtime.faults import Faults, ProcessFault  # noqa: E402
from riskmpc.runtime.lockstep import run_scenario  # noqa: E402
from riskmpc.runtime.node import NodeReport, NodeSpec, StepReport  # noqa: E402
from riskmpc.runtime.transport import free_ports  # noqa: E402
from riskmpc.runtime.world import AgentClock, WorldReport, WorldTick  # noqa: E402
from riskmpc.sim.monitor import PairMetrics  # noqa: E402
from riskmpc.types import ExitStatus  # noqa: E402
from stand_in_bus import RUN  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = {
    **COMPARABLE_CROSSING,
    "sim.real_time_factor": 0.0,
    "runtime.barrier_timeout_s": 5.0,
    "runtime.run_name": RUN,
}
WATCHDOG_S = 30.0  # a run not over by then is stopped (and its test fails on the exit status)


class _Either:
    """The stop event of a thread "process": set by the launcher, or by its SIGKILL."""

    def __init__(self, *events: threading.Event) -> None:
        self.events = events

    def is_set(self) -> bool:
        return any(e.is_set() for e in self.events)


class _CutOff:
    """A child's end of its pipe, which a SIGKILL cuts off: nothing it sends after that arrives."""

    def __init__(self, conn: Connection, killed: threading.Event) -> None:
        self.conn, self.killed = conn, killed

    def send(self, item: object) -> None:
        if not self.killed.is_set():
            self.conn.send(item)

    def close(self) -> None:
        self.conn.close()


class ThreadProcess:
    """A spawned process of `ThreadContext`: its target runs on a thread of this process."""

    _pids = itertools.count(1_000_001)

    def __init__(self, context: ThreadContext, target, args, daemon: bool) -> None:
        assert daemon  # the launcher's children never outlive it
        self.context, self.target, self.args = context, target, args
        self.pid = next(self._pids)
        self.exitcode: int | None = None
        self.killed = threading.Event()
        self.thread = threading.Thread(target=self._main, daemon=True)

    def start(self) -> None:
        entry, launcher, spec, conn, *rest = self.args
        # As spawn does, the child gets a copy of the pipe's end: the launcher closes its own.
        self.conn = _CutOff(Connection(os.dup(conn.fileno()), readable=False), self.killed)
        if isinstance(spec, NodeSpec):
            (stop,) = rest
            rest = [_Either(stop, self.killed)]
        self.call = (entry, launcher, spec, self.conn, *rest)
        self.thread.start()

    def _main(self) -> None:
        try:
            self.target(*self.call)
            self.exitcode = -signal.SIGKILL if self.killed.is_set() else 0
        except BaseException as exc:  # noqa: BLE001 - a crashed process: its exit code says so
            self.context.errors.append(exc)
            self.exitcode = 1
        finally:
            self.conn.close()

    def kill(self) -> None:
        """SIGKILL: dead at once, cut off the bus and its pipe."""
        self.killed.set()
        self.context.bus.mute(self.thread)

    def is_alive(self) -> bool:
        # Killed, it is dead at once, as a SIGKILLed process is; its muted thread ends later.
        return self.thread.is_alive() and not self.killed.is_set()

    def join(self, timeout: float | None = None) -> None:
        if not self.killed.is_set():
            self.thread.join(timeout)


class _Bytes(list):
    """A shared array of signed chars, as `Array("b", ...)`: it holds integers only."""

    def __setitem__(self, index, value) -> None:
        if not isinstance(value, int):
            raise TypeError(f"an integer is required, not {type(value).__name__}")
        super().__setitem__(index, value)


class ThreadContext:
    """`multiprocessing.get_context("spawn")` with threads for processes, on the stand-in bus."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.processes: list[ThreadProcess] = []
        self.errors: list[BaseException] = []
        self.tied: list[int] = []  # the launcher pid each child was tied to (die_with_parent)
        self.signals: list[tuple[int, int]] = []  # os.kill's (pid, signal)

    def Value(self, code: str, initial: float) -> SimpleNamespace:  # noqa: N802 - mp's name
        assert code == "d"
        return SimpleNamespace(value=initial)

    def Array(self, code: str, initial: list[int]) -> _Bytes:  # noqa: N802
        assert code == "b"
        return _Bytes(initial)

    def Event(self) -> threading.Event:  # noqa: N802
        return threading.Event()

    def Pipe(self, duplex: bool):  # noqa: N802
        assert not duplex
        return mp.Pipe(duplex=False)

    def Process(self, target, args, daemon: bool) -> ThreadProcess:  # noqa: N802
        process = ThreadProcess(self, target, args, daemon)
        self.processes.append(process)
        return process

    def kill(self, pid: int, sig: int) -> None:
        self.signals.append((pid, sig))
        next(p for p in self.processes if p.pid == pid).kill()


@pytest.fixture
def threads(bus, monkeypatch) -> ThreadContext:
    """`run_zenoh`'s processes run on threads of the test, on the stand-in bus."""
    context = ThreadContext(bus)

    def get_context(method: str) -> ThreadContext:
        assert method == "spawn"  # a process forked after zenoh.open hangs
        return context

    monkeypatch.setattr(launch, "mp", SimpleNamespace(get_context=get_context))
    monkeypatch.setattr(launch, "os", SimpleNamespace(getpid=os.getpid, kill=context.kill))
    monkeypatch.setattr(launch, "die_with_parent", context.tied.append)
    return context


def _scenario(extra=None):
    return load_scenario(CROSSING, {**FAST, **(extra or {})})


def _watchdog():
    deadline = time.monotonic() + WATCHDOG_S
    return lambda: time.monotonic() > deadline


def test_run_zenoh_flies_the_lockstep_run_and_collects_every_processs_record(
    threads, bus, monkeypatch
):
    port = free_ports(1)[0]
    scenario = _scenario({"runtime.world_port": port})
    lockstep = run_scenario(scenario).rollout
    started, stepped, periods = [], [], []
    monkeypatch.setattr(launch, "check_ros2", lambda s: pytest.fail("runtime.ros2 is off"))
    result = launch.run_zenoh(
        scenario,
        on_step=lambda k, t: stepped.append((k, t)),
        on_start=lambda endpoint, prefix: started.append((endpoint, prefix)),
        stop=_watchdog(),
        on_period=lambda k, t, states, steps: periods.append((k, t, states, steps)),
    )
    assert not threads.errors
    rollout = result.rollout
    assert rollout.exit_status is lockstep.exit_status is ExitStatus.GOAL_REACHED
    assert rollout.error is None
    assert rollout.times == pytest.approx(lockstep.times, abs=1e-12)
    n = len(rollout.times) - 1  # periods
    for a, states in lockstep.states.items():
        np.testing.assert_allclose(rollout.states[a], states, rtol=0, atol=1e-9)
        # Every period's step, in order, as the lockstep loop took it.
        assert [s.plan.step for s in rollout.steps[a]] == list(range(n))
        for got, want in zip(rollout.steps[a], lockstep.steps[a], strict=True):
            np.testing.assert_allclose(got.result.command, want.result.command, atol=1e-9)
    assert rollout.goal_times == pytest.approx(lockstep.goal_times, abs=1e-12)
    assert rollout.path_length == pytest.approx(lockstep.path_length, abs=1e-9)
    assert rollout.pairs.keys() == lockstep.pairs.keys()
    for pair, metrics in lockstep.pairs.items():
        assert rollout.pairs[pair].point_to_shape == pytest.approx(metrics.point_to_shape)
    assert rollout.plant_report["min_altitude_plant_m"] == pytest.approx(
        lockstep.plant_report["min_altitude_plant_m"], abs=1e-9
    )
    # What the metrics need of the scenario (describe).
    for agent in scenario.agents:
        np.testing.assert_array_equal(rollout.goals[agent.id], agent.goal)
    assert rollout.goal_tolerance == scenario.sim.goal_tolerance
    assert rollout.time_budget_s == scenario.mpc.time_budget_s
    # The controllers of the audit record, one per agent, and the run's wall time.
    assert result.scenario is scenario and sorted(result.controllers) == ["a1", "a2"]
    assert 0 < result.wall_time_s < WATCHDOG_S + 30
    # One world and one process per agent, each tied to the launcher, all ended normally.
    world, *agents = threads.processes
    assert len(agents) == 2 and threads.tied == [os.getpid()] * 3
    assert [p.exitcode for p in threads.processes] == [0, 0, 0] and not threads.signals
    # The world listens on the run's endpoint; each agent on its own, connecting to it.
    sessions = {name: (listen, tuple(connect)) for listen, connect, _, name, _ in bus.configs}
    assert sessions["world"] == (f"tcp/127.0.0.1:{port}", ())
    for a in ("a1", "a2"):
        listen, connect = sessions[a]
        assert re.fullmatch(r"tcp/127\.0\.0\.1:\d+", listen) and listen != sessions["world"][0]
        assert connect == (f"tcp/127.0.0.1:{port}",)
    # The hooks: the endpoint once, the plant's progress period by period, and the journal's
    # periods in order (each with its states and steps), a couple of periods behind the world.
    endpoint = f"tcp/127.0.0.1:{port}"
    assert started == [(endpoint, f"riskmpc/{RUN}")]
    ks = [k for k, _ in stepped]
    assert ks == sorted(set(ks)) and 0 < ks[-1] <= n
    for k, t in stepped:
        assert t == pytest.approx(k * scenario.mpc.dt, abs=1e-9)
    assert periods and [p[0] for p in periods] == list(range(len(periods)))
    assert len(periods) <= n - 2
    for k, t, states, steps in periods:
        assert t == rollout.times[k]
        for a in ("a1", "a2"):
            np.testing.assert_array_equal(states[a], rollout.states[a][k])
            assert steps[a].plan.step == k
            np.testing.assert_array_equal(
                steps[a].result.command, rollout.steps[a][k].result.command
            )
    # The runtime record.
    record = result.runtime
    assert record["runtime"] == "zenoh" and record["clock"] == "barrier"
    assert record["real_time_factor"] == 0.0 and record["security"] == "tcp"
    assert record["key_prefix"] == f"riskmpc/{RUN}" and record["world_endpoint"] == endpoint
    assert record["world_max_lag_s"] == 0.0
    assert record["processes"] == {
        "launcher": os.getpid(),
        "world": world.pid,
        "agents": {"a1": [agents[0].pid], "a2": [agents[1].pid]},
    }
    assert record["faults"] == {**Faults().as_dict(), "applied": []}
    assert record["ros2"] == launch.ros2_record(scenario)
    for a, process in zip(("a1", "a2"), agents, strict=True):
        assert record["agents"][a] == {
            "pids": [process.pid],
            "exit_codes": [0],
            "steps": n,
            "commands_received": n,
            "deadline_misses": 0,
            "late_commands": 0,
            "worst_lateness_s": 0.0,
            "hold_periods": 0,
            "barrier_timeouts": 0,
            "stale_neighbour_periods": {"a2" if a == "a1" else "a1": 0},
            "dead_time_periods": 0,
            "largest_dead_time_s": 0.0,
            "reports_complete": True,
            "reports_lost": [],
            "remote": False,
        }
    # Each topic summed over the three processes: what was put on the bus was sent, and
    # every put reached each subscriber (the world hears commands and heartbeats; each node
    # every robot's odometry and every agent's plans).
    topics = record["topics"]
    for name in ("odom", "plan", "cmd", "heartbeat"):
        assert topics[name]["sent"] == bus.put_count[name] > 0
        assert topics[name]["dropped_fault"] == 0 and topics[name]["dropped_bad"] == {}
    assert topics["cmd"]["received"] == bus.put_count["cmd"] == 2 * n
    assert topics["plan"]["received"] == 2 * bus.put_count["plan"]
    assert topics["odom"]["received"] == 2 * bus.put_count["odom"]
    latency = record["latency"]
    assert 0 <= latency["p50_ms"] <= latency["p99_ms"] <= latency["max_ms"]
    maxima = [t["latency"]["max_ms"] for t in topics.values() if t["latency"]["max_ms"]]
    assert maxima and latency["max_ms"] == max(maxima)


def test_a_stopped_run_ends_after_its_period_as_interrupted(threads):
    scenario = _scenario()
    stepped: list[float] = []
    result = launch.run_zenoh(
        scenario,
        on_step=lambda k, t: stepped.append(t),
        stop=lambda: bool(stepped) and stepped[-1] >= 1.0,
    )
    rollout = result.rollout
    assert rollout.exit_status is ExitStatus.INTERRUPTED
    assert rollout.error == "stopped by SIGINT or SIGTERM"
    # It was asked at 1 s of plant time; the world ends its period on the flag, so the run
    # stops well before the goals and the time limit (the poll lags by up to 10 ms of wall).
    assert 1.0 <= rollout.times[-1] < 3.0 < scenario.sim.t_final
    assert not any(rollout.goal_times.values())
    assert [p.exitcode for p in threads.processes] == [0, 0, 0]


def test_a_kill_fault_sigkills_the_agent_whose_robot_then_brakes(threads):
    scenario = _scenario({"sim.t_final": 3.0})
    fault = ProcessFault("a2", 1.0, restart=False)
    result = launch.run_zenoh(scenario, Faults(processes=(fault,)), stop=_watchdog())
    assert not threads.errors
    world, a1, a2 = threads.processes
    record = result.runtime
    (applied,) = record["faults"]["applied"]
    assert applied.pop("applied_at_s") >= 1.0
    assert applied == {**fault.as_dict(), "pid": a2.pid, "killed": True}
    assert threads.signals == [(a2.pid, signal.SIGKILL)]
    agents = record["agents"]
    assert agents["a2"]["exit_codes"] == [-signal.SIGKILL] and agents["a1"]["exit_codes"] == [0]
    # The killed process sent no report; the world held its robot on the brake to the end.
    assert agents["a2"]["reports_complete"] is False and agents["a2"]["reports_lost"] == []
    assert agents["a1"]["reports_complete"] is True
    steps = result.rollout.steps["a2"]
    n = len(result.rollout.times) - 1
    assert [s.plan.step for s in steps] == list(range(len(steps))) and 10 <= len(steps) < n
    assert agents["a2"]["hold_periods"] == n - agents["a2"]["commands_received"] > 0
    assert agents["a1"]["hold_periods"] == 0 and len(result.rollout.steps["a1"]) == n


def test_a_restart_fault_starts_a_fresh_process_whose_steps_continue_the_record(threads):
    scenario = _scenario({"sim.t_final": 4.0})
    faults = Faults(
        processes=(
            ProcessFault("a2", 0.5, restart=False),
            ProcessFault("a2", 1.0, restart=True),
            ProcessFault("a2", 1.5, restart=True),
        )
    )
    result = launch.run_zenoh(scenario, faults, stop=_watchdog())
    assert not threads.errors
    world, a1, first, second, third = threads.processes
    assert [p.args[2].incarnation for p in (first, second, third)] == [0, 1, 2]
    assert {p.args[2].agent_id for p in (first, second, third)} == {"a2"}
    assert threads.tied == [os.getpid()] * 5
    killed, restarted, again = result.runtime["faults"]["applied"]
    assert killed["pid"] == first.pid and killed["killed"] is True and "new_pid" not in killed
    # By the first restart the process was dead already: it is not killed again, only replaced.
    assert restarted["pid"] == first.pid and "killed" not in restarted
    assert restarted["new_pid"] == second.pid and restarted["kind"] == "restart"
    # The second restart kills the running incarnation and starts the next.
    assert (again["pid"], again["killed"], again["new_pid"]) == (second.pid, True, third.pid)
    assert threads.signals == [(first.pid, signal.SIGKILL), (second.pid, signal.SIGKILL)]
    record = result.runtime["agents"]["a2"]
    pids = [first.pid, second.pid, third.pid]
    assert record["pids"] == pids and record["exit_codes"] == [-9, -9, 0]
    assert result.runtime["processes"]["agents"]["a2"] == pids
    assert record["reports_complete"] is False  # the killed incarnations' reports never came
    # A restarted process steps on its first odometry without waiting for plans it cannot
    # have heard (it subscribed after they were sent): no barrier ran out.
    assert record["barrier_timeouts"] == 0
    # The steps of both incarnations, by period: a gap while no process ran, none twice.
    periods = [s.plan.step for s in result.rollout.steps["a2"]]
    n = len(result.rollout.times) - 1
    assert periods == sorted(set(periods)) and periods[-1] == n - 1
    assert len(periods) < n and periods[0] == 0


NAME_AND_PORT = (
    "--remote: set runtime.run_name and runtime.world_port, so that the remote agents know "
    "where to connect and which keys to use"
)


@pytest.mark.parametrize(
    ("settings", "remote", "fault", "message"),
    [
        ({}, ("a3",), None, "--remote: unknown agents ['a3'] (agents: ['a1', 'a2'])"),
        ({"runtime.run_name": "", "runtime.world_port": 7447}, ("a2",), None, NAME_AND_PORT),
        ({}, ("a2",), None, NAME_AND_PORT),
        (
            {"runtime.world_port": 7447},
            ("a2",),
            ProcessFault("a2", 1.0, restart=True),
            "--fault kill/restart: only for agents started here, not --remote ones",
        ),
    ],
)
def test_run_zenoh_refuses_bad_remote_settings_before_it_starts_a_process(
    threads, settings, remote, fault, message
):
    faults = Faults(processes=(fault,)) if fault else None
    with pytest.raises(ValueError) as refused:
        launch.run_zenoh(_scenario(settings), faults, remote=remote)
    assert str(refused.value) == message
    assert threads.processes == []


def test_a_world_whose_agents_never_come_up_ends_the_run_with_a_clear_error(threads, monkeypatch):
    checked = []
    monkeypatch.setattr(launch, "check_security", lambda s, names: checked.append(list(names)))
    port = free_ports(1)[0]
    scenario = _scenario({"runtime.world_port": port, "runtime.barrier_timeout_s": 0.5})
    with pytest.raises(RuntimeError) as error:
        launch.run_zenoh(scenario, remote=("a2",))  # nobody starts a2
    assert str(error.value) == (
        "the world process ended without a result (agents did not come up in 0.5 s, or it "
        "crashed; exit code 0)"
    )
    assert checked == [["world", "a1"]]  # the processes started here
    world, a1 = threads.processes  # none for a2; both stopped at shutdown
    assert not world.is_alive() and not a1.is_alive() and a1.args[2].agent_id == "a1"


def test_a_childs_reader_keeps_its_reports_and_says_why_the_last_one_was_lost():
    parent, child = mp.Pipe(duplex=False)
    reader = launch._Child(SimpleNamespace(), parent)
    child.send({"report": 1})
    child.send_bytes(b"cut off mid-send")  # what a SIGKILL can leave in the pipe
    reader.start_reading()
    assert reader.reader.daemon  # a pipe that never closes cannot hold the launcher's exit
    reader.reader.join(5)
    assert not reader.reader.is_alive()
    assert reader.received == [{"report": 1}]
    assert reader.lost is not None and reader.lost.startswith("UnpicklingError: ")
    child.close()
    # A child that exits after its last report: read to the end, nothing lost.
    parent, child = mp.Pipe(duplex=False)
    reader = launch._Child(SimpleNamespace(), parent)
    reader.start_reading()
    child.send("a")
    child.send("b")
    child.close()
    reader.reader.join(5)
    assert not reader.reader.is_alive()
    assert (reader.received, reader.lost) == (["a", "b"], None)


def _step(k: int):
    return SimpleNamespace(plan=SimpleNamespace(step=k))


def _tick(k: int) -> WorldTick:
    return WorldTick(k, 0.1 * k, {"a1": np.full(6, k), "a2": np.full(6, -k)})


def test_the_feed_hands_each_period_on_once_two_periods_behind_the_world():
    world = SimpleNamespace(received=[])
    first, second = SimpleNamespace(received=[]), SimpleNamespace(received=[])
    launcher = SimpleNamespace(ids=["a1", "a2"], agents={"a1": [first], "a2": []})
    got = []
    feed = launch._Feed(world, launcher, lambda *period: got.append(period))
    world.received += [_tick(0), _tick(1), "something else"]
    first.received += [StepReport("a1", _step(0), ()), "not a step"]
    feed()
    assert got == []  # the world is not yet two periods further on
    world.received.append(_tick(2))
    feed()
    assert [(k, t) for k, t, _, _ in got] == [(0, 0.0)]
    _, _, states, steps = got[0]
    np.testing.assert_array_equal(states["a2"], np.zeros(6))
    assert steps == {"a1": first.received[0].step, "a2": None}  # a2's step did not come
    # a1's step of period 1 came late, from a restarted process; the world went on to 4.
    launcher.agents["a1"].append(second)
    second.received.append(StepReport("a1", _step(1), ()))
    world.received += [_tick(3), _tick(4)]
    feed()
    assert [k for k, *_ in got] == [0, 1, 2]
    assert got[1][3] == {"a1": second.received[0].step, "a2": None}
    assert got[2][3] == {"a1": None, "a2": None}
    np.testing.assert_array_equal(got[2][2]["a1"], np.full(6, 2))
    feed()  # nothing new: nothing handed on twice, and no step kept once handed on
    assert len(got) == 3 and feed.steps == {"a1": {}, "a2": {}}


def test_shutdown_stops_the_children_and_kills_one_that_does_not_exit(monkeypatch):
    monkeypatch.setattr(launch, "_JOIN_S", 0.2)

    class Stuck:
        """A child process that exits only when killed."""

        def __init__(self, exits: bool) -> None:
            self.exits, self.killed, self.joins = exits, False, []

        def join(self, timeout):
            self.joins.append(timeout)

        def is_alive(self):
            return not (self.exits or self.killed)

        def kill(self):
            self.killed = True

    world, agent = Stuck(exits=True), Stuck(exits=False)
    reader = threading.Thread(target=lambda: None)
    reader.start()
    launcher = SimpleNamespace(
        stop=threading.Event(),
        agents={"a1": [SimpleNamespace(process=agent, reader=None)]},
    )
    launch._Launcher.shutdown(launcher, SimpleNamespace(process=world, reader=reader))
    assert launcher.stop.is_set()
    assert not world.killed and agent.killed
    # Each waits out what is left of one shared deadline; the killed one 5 s more.
    assert 0 < world.joins[0] <= 0.2 and len(world.joins) == 1
    assert agent.joins[0] <= world.joins[0] and agent.joins[1] == 5.0


def test_percentiles_of_latencies_by_hand():
    assert launch._percentiles([]) == {"p50_ms": None, "p99_ms": None, "max_ms": None}
    assert launch._percentiles([4.0, 1.0, 3.0, 2.0]) == pytest.approx(
        {"p50_ms": 2.5, "p99_ms": 3.97, "max_ms": 4.0}
    )


def _topics(sent, received, fault, bad, latency):
    return {
        "sent": sent,
        "received": received,
        "dropped_fault": fault,
        "dropped_bad": bad,
        "latency_ms": latency,
    }


def test_the_runtime_record_sums_the_processes_and_the_incarnations_of_each_agent(tmp_path):
    scenario = _scenario({"runtime.tls_dir": str(tmp_path), "sim.real_time_factor": 1.0})
    clocks = {"a1": AgentClock(3, 1, 2, 0.04, 5, 1), "a2": AgentClock()}
    report = WorldReport(7, [], {}, ExitStatus.GOAL_REACHED, {}, {}, {}, clocks)
    report.topics = {"cmd": _topics(0, 4, 1, {"width": 2}, [1.0])}
    report.max_lag_s = 0.25
    first = NodeReport(
        "a1",
        11,
        0,
        stale_periods={"a2": 2},
        barrier_timeouts=2,
        dead_time_periods=1,
        largest_dead_time_s=0.3,
        topics={"cmd": _topics(3, 0, 0, {"width": 1, "nan": 4}, [3.0])},
    )
    second = NodeReport(
        "a1",
        12,
        1,
        stale_periods={"a2": 5},
        barrier_timeouts=1,
        dead_time_periods=3,
        largest_dead_time_s=0.1,
        topics={"plan": _topics(6, 2, 1, {}, [])},
    )
    children = [
        SimpleNamespace(
            process=SimpleNamespace(pid=11, exitcode=-9),
            received=[first],
            lost="UnpicklingError: cut",
        ),
        SimpleNamespace(
            process=SimpleNamespace(pid=12, exitcode=0), received=[second, "x"], lost=None
        ),
        SimpleNamespace(process=SimpleNamespace(pid=13, exitcode=None), received=[], lost=None),
    ]
    launcher = SimpleNamespace(
        ids=["a1", "a2"],
        agents={"a1": children, "a2": []},
        remote=("a2",),
        run_id="rx",
        world_endpoint="tls/127.0.0.1:9",
        applied=[{"kind": "kill"}],
    )
    rollout = SimpleNamespace(steps={"a1": [1, 2, 3], "a2": []})
    world = SimpleNamespace(process=SimpleNamespace(pid=7))
    faults = Faults(drop=0.1)
    record = launch._runtime_record(scenario, faults, launcher, world, report, rollout)
    assert record["security"] == "mtls+acl" and record["clock"] == "paced"
    assert record["real_time_factor"] == 1.0 and record["world_max_lag_s"] == 0.25
    assert record["key_prefix"] == "riskmpc/rx" and record["world_endpoint"] == "tls/127.0.0.1:9"
    assert record["faults"] == {**faults.as_dict(), "applied": [{"kind": "kill"}]}
    assert record["processes"] == {
        "launcher": os.getpid(),
        "world": 7,
        "agents": {"a1": [11, 12, 13], "a2": []},
    }
    assert record["topics"] == {
        "cmd": {
            "sent": 3,
            "received": 4,
            "dropped_fault": 1,
            "dropped_bad": {"width": 3, "nan": 4},
            "latency": {"p50_ms": 2.0, "p99_ms": pytest.approx(2.98), "max_ms": 3.0},
        },
        "plan": {
            "sent": 6,
            "received": 2,
            "dropped_fault": 1,
            "dropped_bad": {},
            "latency": {"p50_ms": None, "p99_ms": None, "max_ms": None},
        },
    }
    assert record["latency"] == {"p50_ms": 2.0, "p99_ms": pytest.approx(2.98), "max_ms": 3.0}
    assert record["agents"]["a1"] == {
        "pids": [11, 12, 13],
        "exit_codes": [-9, 0, None],
        "steps": 3,
        "commands_received": 3,
        "deadline_misses": 2,
        "late_commands": 1,
        "worst_lateness_s": 0.04,
        "hold_periods": 5,
        "barrier_timeouts": 1 + 2 + 1,  # the world's and both incarnations'
        "stale_neighbour_periods": {"a2": 7},
        "dead_time_periods": 3,  # the largest of the incarnations
        "largest_dead_time_s": 0.3,
        "reports_complete": False,  # two reports from three processes
        "reports_lost": ["UnpicklingError: cut"],
        "remote": False,
    }
    remote = record["agents"]["a2"]
    assert remote["remote"] is True and remote["reports_complete"] is True
    assert (remote["dead_time_periods"], remote["largest_dead_time_s"]) == (0, 0.0)
    assert remote["stale_neighbour_periods"] == {} and remote["steps"] == 0


def test_the_launcher_asks_for_free_ports_on_the_listen_host(threads, monkeypatch):
    asked = []

    def free_ports(n, host):
        asked.append((n, host))
        return [7100 + len(asked)]

    monkeypatch.setattr(launch, "free_ports", free_ports)
    launcher = launch._Launcher(_scenario({"runtime.listen_host": "localhost"}), Faults(), ())
    assert launcher.world_endpoint == "tcp/localhost:7101"
    launcher.start_agent("a1")
    (process,) = threads.processes
    assert process.args[2].listen == "tcp/localhost:7102"
    assert asked == [(1, "localhost"), (1, "localhost")]
    launcher.stop.set()
    process.join(10)
    assert not process.is_alive()


def test_the_launcher_listens_with_tls_when_the_run_has_certificates(threads, tmp_path):
    plain = launch._Launcher(_scenario({"runtime.world_port": 7001}), Faults(), ())
    assert plain.world_endpoint == "tcp/127.0.0.1:7001" and plain.run_id == RUN
    unnamed = launch._Launcher(_scenario({"runtime.run_name": ""}), Faults(), ())
    assert len(unnamed.run_id) == 8 and int(unnamed.run_id, 16) >= 0  # a fresh random name
    secure = launch._Launcher(_scenario({"runtime.tls_dir": str(tmp_path)}), Faults(), ())
    assert secure.world_endpoint.startswith("tls/127.0.0.1:")
    secure.alive[1] = 0  # as after a kill
    secure.start_agent("a2")
    assert secure.alive == [1, 1]
    (process,) = threads.processes
    spec = process.args[2]
    assert spec.listen.startswith("tls/127.0.0.1:") and spec.connect == (secure.world_endpoint,)
    assert (spec.agent_id, spec.run, spec.incarnation) == ("a2", RUN, 0)
    secure.stop.set()
    process.join(10)
    assert not process.is_alive() and process.exitcode == 0


def test_the_rollout_takes_each_periods_newest_step_and_none_past_the_last_period():
    scenario = _scenario()
    report = WorldReport.before_run(7, ["a1", "a2"], {})
    report.times = [0.0, 0.1, 0.2]  # two periods
    report.states = {"a1": [np.zeros(6)] * 3, "a2": [np.ones(6)] * 3}
    report.exit_status = ExitStatus.TIME_LIMIT
    report.goal_times, report.path_length = {"a1": None, "a2": 0.15}, {"a1": 0.0, "a2": 1.0}
    report.plant = {"min_altitude_plant_m": 0.9}
    s0, s1, late, again = _step(0), _step(1), _step(2), _step(1)
    first = SimpleNamespace(received=[StepReport("a1", s0, ()), StepReport("a1", s1, ())])
    # A restarted process stepped period 1 again, and on odometry of the final state.
    second = SimpleNamespace(
        received=["x", StepReport("a1", again, ()), StepReport("a1", late, ())]
    )
    launcher = SimpleNamespace(scenario=scenario, agents={"a1": [first, second], "a2": []})
    rollout = launch._rollout(report, launcher)
    assert rollout.steps == {"a1": [s0, again], "a2": []}
    assert rollout.times == [0.0, 0.1, 0.2] and rollout.states is report.states
    assert rollout.exit_status is ExitStatus.TIME_LIMIT and rollout.error is None
    assert rollout.goal_times == {"a1": None, "a2": 0.15}
    assert rollout.path_length == {"a1": 0.0, "a2": 1.0}
    assert rollout.plant_report == {"min_altitude_plant_m": 0.9}
    assert rollout.goal_tolerance == scenario.sim.goal_tolerance
    # The metrics a summary takes from it.
    np.testing.assert_array_equal(rollout.state_array("a2"), np.ones((3, 6)))
    assert not rollout.collided
    rollout.pairs = {("a1", "a2"): PairMetrics(2.0, 0.7), ("a1", "a3"): PairMetrics(1.0, 0.4)}
    assert rollout.min_pairwise_distance() == 0.4


def test_a_ros2_run_is_checked_before_any_process_starts(threads, monkeypatch):
    checked = []

    def check_ros2(scenario):
        checked.append(scenario)
        raise ValueError("runtime.ros2: refused here")

    monkeypatch.setattr(launch, "check_ros2", check_ros2)
    scenario = _scenario({"runtime.ros2": True})
    with pytest.raises(ValueError, match="refused here"):
        launch.run_zenoh(scenario)
    assert checked == [scenario] and threads.processes == []
