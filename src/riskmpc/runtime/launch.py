"""Launch a run over Zenoh: one world process and one process per agent; ports, faults, shutdown.

Processes start with the `spawn` method (a process forked after `zenoh.open` hangs). The
launcher itself opens no Zenoh session: it reads the plant time from shared memory to time the
kill/restart faults, and collects the run record from each child over a local
`multiprocessing` pipe (parent and child on one machine; nothing crosses a network but the
msgspec messages). A killed controller only ends its own pipe: the world and the run go on.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import secrets
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskmpc.config import ScenarioConfig
from riskmpc.lifetime import die_with_parent
from riskmpc.ros2.mirror import check_ros2, ros2_record
from riskmpc.runner import build_agents, make_dynamics
from riskmpc.runtime.faults import Faults, ProcessFault
from riskmpc.runtime.node import NodeReport, NodeSpec, StepReport, node_main
from riskmpc.runtime.result import PeriodHook, Rollout, RunResult, describe
from riskmpc.runtime.security import WORLD, check_security
from riskmpc.runtime.transport import free_ports
from riskmpc.runtime.world import WorldReport, WorldSpec, WorldTick, world_main
from riskmpc.types import ExitStatus

__all__ = ["run_zenoh"]

_JOIN_S = 20.0  # wall time a child gets to exit after the run before it is killed


@dataclass
class _Child:
    """One spawned process and what it sent back."""

    process: Any
    conn: Any
    received: list[Any] = field(default_factory=list)
    reader: threading.Thread | None = None
    lost: str | None = None  # why the last report could not be read (cut off by SIGKILL)

    def start_reading(self) -> None:
        def read() -> None:
            while True:
                try:
                    self.received.append(self.conn.recv())
                except (EOFError, OSError):  # the child exited or was killed
                    return
                except Exception as exc:  # a report cut off mid-send cannot be decoded
                    self.lost = f"{type(exc).__name__}: {exc}"
                    return

        self.reader = threading.Thread(target=read, daemon=True)
        self.reader.start()


class _Launcher:
    def __init__(self, scenario: ScenarioConfig, faults: Faults, remote: tuple[str, ...]) -> None:
        self.scenario, self.faults, self.remote = scenario, faults, remote
        self.ctx = mp.get_context("spawn")
        self.ids = [a.id for a in scenario.agents]
        settings = scenario.runtime
        self.host = settings.listen_host
        self.run_id = settings.run_name or secrets.token_hex(4)
        port = settings.world_port or free_ports(1, self.host)[0]
        self.scheme = "tls" if settings.tls_dir else "tcp"
        self.world_endpoint = f"{self.scheme}/{self.host}:{port}"
        self.plant_time = self.ctx.Value("d", 0.0)
        self.alive = self.ctx.Array("b", [1] * len(self.ids))
        self.stop = self.ctx.Event()
        self.interrupt = self.ctx.Event()  # the world ends the run after its period
        self.data = scenario.model_dump(mode="json")
        self.agents: dict[str, list[_Child]] = {a: [] for a in self.ids}
        self.applied: list[dict[str, Any]] = []

    def start_world(self) -> _Child:
        spec = WorldSpec(self.data, self.run_id, self.world_endpoint, self.faults)
        return self._spawn(world_main, spec, self.plant_time, self.alive, self.interrupt)

    def start_agent(self, agent_id: str) -> None:
        port = free_ports(1, self.host)[0]
        spec = NodeSpec(
            self.data,
            agent_id,
            self.run_id,
            f"{self.scheme}/{self.host}:{port}",
            (self.world_endpoint,),
            self.faults,
            incarnation=len(self.agents[agent_id]),
        )
        self.agents[agent_id].append(self._spawn(node_main, spec, self.stop))
        self.alive[self.ids.index(agent_id)] = 1

    def _spawn(self, target: Callable[..., None], *args: Any) -> _Child:
        parent, child = self.ctx.Pipe(duplex=False)
        process = self.ctx.Process(
            target=_tied, args=(target, os.getpid(), args[0], child, *args[1:]), daemon=True
        )
        process.start()
        child.close()
        out = _Child(process, parent)
        out.start_reading()
        return out

    def apply(self, fault: ProcessFault) -> None:
        current = self.agents[fault.agent][-1].process
        record = {**fault.as_dict(), "applied_at_s": self.plant_time.value, "pid": current.pid}
        if current.is_alive():
            self.alive[self.ids.index(fault.agent)] = 0
            os.kill(current.pid, signal.SIGKILL)
            current.join(5.0)
            record["killed"] = True
        if fault.restart:
            self.start_agent(fault.agent)
            record["new_pid"] = self.agents[fault.agent][-1].process.pid
        self.applied.append(record)

    def shutdown(self, world: _Child) -> None:
        self.stop.set()
        children = [world, *(c for cs in self.agents.values() for c in cs)]
        deadline = time.monotonic() + _JOIN_S
        for child in children:
            child.process.join(max(0.0, deadline - time.monotonic()))
            if child.process.is_alive():
                child.process.kill()
                child.process.join(5.0)
            if child.reader is not None:
                child.reader.join(5.0)


class _Feed:
    """Hands the periods to `on_period` as the world's ticks come, each with the steps the
    agents reported for it; a period waits until the world is `_FEED_LAG` periods further on,
    since an agent's report can come after the world has stepped on its command."""

    def __init__(self, world: _Child, launcher: _Launcher, on_period: PeriodHook) -> None:
        self.world, self.launcher, self.on_period = world, launcher, on_period
        self.read = 0  # entries of world.received looked at
        self.ticks: list[WorldTick] = []
        self.steps: dict[str, dict[int, Any]] = {a: {} for a in launcher.ids}
        self.seen: dict[int, int] = {}  # id(child) -> entries of its received looked at

    def __call__(self) -> None:
        received = self.world.received
        while self.read < len(received):
            item = received[self.read]
            self.read += 1
            if isinstance(item, WorldTick):
                self.ticks.append(item)
        for agent_id, children in self.launcher.agents.items():
            for child in children:
                got = child.received
                for item in got[self.seen.get(id(child), 0) :]:
                    if isinstance(item, StepReport):
                        self.steps[agent_id][item.step.plan.step] = item.step
                self.seen[id(child)] = len(got)
        while len(self.ticks) > _FEED_LAG:
            tick = self.ticks.pop(0)
            steps = {a: self.steps[a].pop(tick.k, None) for a in self.launcher.ids}
            self.on_period(tick.k, tick.time_s, tick.states, steps)


_FEED_LAG = 2


def _tied(target: Callable[..., None], launcher: int, *args: Any) -> None:
    """A child's entry: it dies with the launcher (SIGKILLed or not), then runs `target`."""
    die_with_parent(launcher)
    target(*args)


def run_zenoh(
    scenario: ScenarioConfig,
    faults: Faults | None = None,
    on_step: Callable[[int, float], None] | None = None,
    on_start: Callable[[str, str], None] | None = None,
    remote: tuple[str, ...] = (),
    stop: Callable[[], bool] | None = None,
    on_period: PeriodHook | None = None,
) -> RunResult:
    """Run a scenario with the world and every agent in its own process, over Zenoh.

    Args:
        scenario: The validated scenario; `sim.real_time_factor` sets the clock.
        faults: Faults to inject (none by default).
        on_step: Called with (period, plant time) as the plant advances (progress bars).
        on_start: Called with (world endpoint, key prefix) once the processes are started,
            e.g. to attach another Zenoh peer (a recorder, a bridge, a test).
        remote: Agents not started here: their processes (`riskmpc agent`, e.g. on another
            machine) connect to the world's endpoint; their steps stay with them.
        stop: Asked every 10 ms; once true, the world ends the run after its current period
            (exit status "interrupted"), and the records are collected as after any other end.
        on_period: Called with each period as in `run_closed_loop` (a journal), a couple of
            periods behind the world; a step that did not come is None.
    """
    start = time.perf_counter()
    faults = faults or Faults()
    ids = [a.id for a in scenario.agents]
    unknown = [a for a in remote if a not in ids]
    if unknown:
        raise ValueError(f"--remote: unknown agents {unknown} (agents: {ids})")
    if remote and not (scenario.runtime.run_name and scenario.runtime.world_port):
        raise ValueError(
            "--remote: set runtime.run_name and runtime.world_port, so that the remote "
            "agents know where to connect and which keys to use"
        )
    if any(p.agent in remote for p in faults.processes):
        raise ValueError("--fault kill/restart: only for agents started here, not --remote ones")
    if scenario.runtime.ros2:
        check_ros2(scenario)
    local = [WORLD, *(a for a in ids if a not in remote)]
    check_security(scenario, local)
    launcher = _Launcher(scenario, faults, tuple(remote))
    world = launcher.start_world()
    pending = list(faults.processes)
    dt, k = scenario.mpc.dt, 0
    feed = None if on_period is None else _Feed(world, launcher, on_period)
    try:
        for agent_id in launcher.ids:
            if agent_id not in remote:
                launcher.start_agent(agent_id)
        if on_start is not None:
            on_start(launcher.world_endpoint, f"riskmpc/{launcher.run_id}")
        # The reader ends when the world's pipe closes: after its report, or when it died.
        while world.reader is not None and world.reader.is_alive():
            now = launcher.plant_time.value
            while pending and now >= pending[0].at_s:
                launcher.apply(pending.pop(0))
            if on_step is not None and round(now / dt) > k:
                k = round(now / dt)
                on_step(k, now)
            if stop is not None and stop():
                launcher.interrupt.set()
            if feed is not None:
                feed()
            time.sleep(0.01)
    finally:
        launcher.shutdown(world)
    reports = [r for r in world.received if isinstance(r, WorldReport)]
    if not reports or not reports[0].started:
        raise RuntimeError(
            "the world process ended without a result (agents did not come up in "
            f"{scenario.runtime.barrier_timeout_s} s, or it crashed; exit code "
            f"{world.process.exitcode})"
        )
    report = reports[0]
    # The launcher's own agents (never stepped) supply the controllers for the audit record;
    # built after the run, so that they do not take CPU from the processes.
    agents, _ = build_agents(scenario, make_dynamics(scenario.model))
    rollout = _rollout(report, launcher)
    runtime = _runtime_record(scenario, faults, launcher, world, report, rollout)
    return RunResult(scenario, rollout, agents, time.perf_counter() - start, runtime)


def _rollout(report: WorldReport, launcher: _Launcher) -> Rollout:
    """The world's trajectory with each agent's steps (by period; gaps where none came)."""
    rollout = Rollout(times=list(report.times), states=report.states)
    rollout.exit_status = report.exit_status
    if report.exit_status is ExitStatus.INTERRUPTED:
        rollout.error = "stopped by SIGINT or SIGTERM"
    rollout.pairs, rollout.goal_times = report.pairs, report.goal_times
    rollout.path_length = report.path_length
    rollout.plant_report = report.plant
    describe(rollout, launcher.scenario)
    n_periods = len(report.times) - 1
    for agent_id, children in launcher.agents.items():
        steps = {
            r.step.plan.step: r.step
            for child in children
            for r in child.received
            if isinstance(r, StepReport) and r.step.plan.step < n_periods
        }
        rollout.steps[agent_id] = [steps[k] for k in sorted(steps)]
    return rollout


def _percentiles(samples: list[float]) -> dict[str, float | None]:
    if not samples:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None}
    values = np.asarray(samples, float)
    return {
        "p50_ms": float(np.percentile(values, 50)),
        "p99_ms": float(np.percentile(values, 99)),
        "max_ms": float(values.max()),
    }


def _runtime_record(
    scenario: ScenarioConfig,
    faults: Faults,
    launcher: _Launcher,
    world: _Child,
    report: WorldReport,
    rollout: Rollout,
) -> dict[str, Any]:
    """The summary's `runtime` section (see docs/runtime.md)."""
    node_reports = {
        a: [r for c in children for r in c.received if isinstance(r, NodeReport)]
        for a, children in launcher.agents.items()
    }
    topic_reports = [report.topics] + [r.topics for rs in node_reports.values() for r in rs]
    topics: dict[str, dict[str, Any]] = {}
    latencies: list[float] = []
    for per_process in topic_reports:
        for name, s in per_process.items():
            t = topics.setdefault(
                name, {"sent": 0, "received": 0, "dropped_fault": 0, "dropped_bad": {}, "lat": []}
            )
            t["sent"] += s["sent"]
            t["received"] += s["received"]
            t["dropped_fault"] += s["dropped_fault"]
            for reason, n in s["dropped_bad"].items():
                t["dropped_bad"][reason] = t["dropped_bad"].get(reason, 0) + n
            t["lat"].extend(s["latency_ms"])
            latencies.extend(s["latency_ms"])
    for t in topics.values():
        t["latency"] = _percentiles(t.pop("lat"))
    agents = {}
    for a in launcher.ids:
        clock = report.clocks[a]
        stale: dict[str, int] = {}
        for r in node_reports[a]:
            for j, n in r.stale_periods.items():
                stale[j] = stale.get(j, 0) + n
        agents[a] = {
            "pids": [c.process.pid for c in launcher.agents[a]],
            "exit_codes": [c.process.exitcode for c in launcher.agents[a]],
            "steps": len(rollout.steps[a]),
            "commands_received": clock.commands,
            "deadline_misses": clock.deadline_misses,
            "late_commands": clock.late_commands,
            "worst_lateness_s": clock.worst_lateness_s,
            "hold_periods": clock.hold_periods,
            "barrier_timeouts": clock.barrier_timeouts
            + sum(r.barrier_timeouts for r in node_reports[a]),
            "stale_neighbour_periods": stale,
            "dead_time_periods": max((r.dead_time_periods for r in node_reports[a]), default=0),
            "largest_dead_time_s": max(
                (r.largest_dead_time_s for r in node_reports[a]), default=0.0
            ),
            "reports_complete": len(node_reports[a]) == len(launcher.agents[a]),
            "reports_lost": [c.lost for c in launcher.agents[a] if c.lost is not None],
            "remote": a in launcher.remote,
        }
    return {
        "runtime": "zenoh",
        "real_time_factor": scenario.sim.real_time_factor,
        "clock": "barrier" if scenario.sim.real_time_factor == 0 else "paced",
        "key_prefix": f"riskmpc/{launcher.run_id}",
        "world_endpoint": launcher.world_endpoint,
        # Mutual TLS and the access-control list (runtime.security), or plain TCP.
        "security": "mtls+acl" if scenario.runtime.tls_dir else "tcp",
        "world_max_lag_s": report.max_lag_s,
        "processes": {
            "launcher": os.getpid(),
            "world": world.process.pid,
            "agents": {a: agents[a]["pids"] for a in launcher.ids},
        },
        "topics": topics,
        "latency": _percentiles(latencies),
        "agents": agents,
        "faults": {**faults.as_dict(), "applied": launcher.applied},
        "ros2": ros2_record(scenario),
    }
