"""The world process: owns the plant, publishes odometry, applies commands, checks collisions.

Clock (`sim.real_time_factor`, rtf):
- rtf = 0, barrier: the plant steps one control period once every live agent's command for it
  has arrived, exactly like the lockstep loop (so a run is deterministic).
- rtf > 0, paced: plant time advances at rtf plant seconds per wall second, in ticks of about
  20 ms. The command an agent computes from the odometry of period k must arrive before the
  paced clock reaches t_k + dt (its deadline, at wall time start + (t_k + dt) / rtf); whatever
  arrives is applied from the next tick on, and until then the plant plays on the last
  command's planned inputs (one row per period). An agent from which no command has come for
  `runtime.stale_periods` periods (a dead or cut-off controller) gets the robot's brake input:
  its robot comes to rest and hovers where it is, like an autopilot that loses its offboard link
  and switches to position hold (PX4's offboard-loss failsafe). Holding the last command
  instead would keep accelerating a double integrator without bound.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskmpc.config import ScenarioConfig
from riskmpc.ros2.mirror import WORLD_NODE, mirror_for
from riskmpc.runner import make_dynamics, make_plant
from riskmpc.runtime.deadtime import played_input
from riskmpc.runtime.faults import Faults
from riskmpc.runtime.security import WORLD, run_session_config
from riskmpc.runtime.transport import Inbox, Keys, Outbox, open_session
from riskmpc.sim.simulator import PairMetrics
from riskmpc.types import ExitStatus, FloatArray
from riskmpc.wire.messages import BadMessage, Command, Heartbeat, Odometry, now_ns

__all__ = ["AgentClock", "WorldReport", "WorldSpec", "WorldTick", "world_main"]

_TICK_S = 0.02  # paced mode: plant time between command checks [s] (the plant step costs CPU)
_REPUBLISH_S = 0.5  # barrier mode: odometry is re-sent while waiting (late joiners, losses)


@dataclass(frozen=True)
class WorldSpec:
    """Everything the world process needs; plain data."""

    scenario: dict[str, Any]
    run: str
    listen: str
    faults: Faults


@dataclass
class AgentClock:
    """Deadline bookkeeping of one agent (paced mode; barrier mode has no deadlines).

    Attributes:
        commands: Commands received (newest-first arrivals; an overtaken one is not counted).
        deadline_misses: Periods whose command had not arrived by t_k + dt, while the agent's
            process was alive.
        worst_lateness_s: Largest arrival - deadline over the commands that came late [plant s].
        hold_periods: Periods in which the robot was on its brake input (no live controller).
    """

    commands: int = 0
    late_commands: int = 0
    deadline_misses: int = 0
    worst_lateness_s: float = 0.0
    hold_periods: int = 0
    barrier_timeouts: int = 0


@dataclass(frozen=True)
class WorldTick:
    """One period as the world saw it, sent to the launcher as the run goes (its journal)."""

    k: int
    time_s: float  # t_k [s]
    states: dict[str, FloatArray]  # every robot's state at t_k


@dataclass
class WorldReport:
    """What the world process hands the launcher at the end of a run."""

    pid: int
    times: list[float]
    states: dict[str, list[FloatArray]]
    exit_status: ExitStatus
    pairs: dict[tuple[str, str], PairMetrics]
    goal_times: dict[str, float | None]
    path_length: dict[str, float]
    clocks: dict[str, AgentClock]
    topics: dict[str, dict[str, Any]] = field(default_factory=dict)
    started: bool = True
    max_lag_s: float = 0.0  # paced mode: how far the plant fell behind the paced clock [s]
    plant: dict[str, Any] = field(default_factory=dict)  # the plant's own report (contacts...)

    @classmethod
    def before_run(cls, pid: int, ids: list[str], clocks: dict[str, AgentClock]) -> WorldReport:
        """A report with nothing recorded yet, for `_World.run` to fill in."""
        return cls(
            pid=pid,
            times=[],
            states={a: [] for a in ids},
            exit_status=ExitStatus.RUNNING,
            pairs={},
            goal_times={},
            path_length={},
            clocks=clocks,
        )


def _ticks_per_period(scenario: ScenarioConfig) -> int:
    """Paced mode: ticks per control period, each a whole number of plant steps."""
    dt, plant_dt = scenario.mpc.dt, scenario.sim.plant_dt
    steps = round(dt / plant_dt)
    ticks = max(1, round(dt / _TICK_S))
    while steps % ticks:
        ticks -= 1
    return ticks


class _World:
    def __init__(
        self, spec: WorldSpec, session: Any, plant_time: Any, alive: Any, interrupt: Any
    ) -> None:
        self.scenario = scenario = ScenarioConfig.model_validate(spec.scenario)
        self.ids = [a.id for a in scenario.agents]
        self.dt = scenario.mpc.dt
        self.rtf = scenario.sim.real_time_factor
        self.ticks = 1 if self.rtf == 0 else _ticks_per_period(scenario)
        self.plant = make_plant(scenario, make_dynamics(scenario.model), self.dt / self.ticks)
        self.dynamics = self.plant.dynamics
        self.plant_time, self.alive, self.interrupt = plant_time, alive, interrupt
        keys, cap = Keys(spec.run), scenario.runtime.max_message_bytes
        self.ros2 = mirror_for(session, scenario, self.dynamics, WORLD_NODE)
        self.out = Outbox(session, keys, None if self.ros2 is None else self.ros2.publish)
        n_u, n_x = self.dynamics.n_u, self.dynamics.n_x

        def check(c: Command) -> None:
            if len(c.command) != n_u:
                raise BadMessage("wrong_shape", f"{len(c.command)} inputs, the model has {n_u}")
            # The decoder checked that the rows agree with one another; the model fixes their
            # widths, which the world's queue of planned inputs relies on.
            if c.states and (len(c.states[0]) != n_x or len(c.gains[0]) != n_u * n_x):
                raise BadMessage(
                    "wrong_plan_shape",
                    f"states of {len(c.states[0])} and gains of {len(c.gains[0])} entries, the "
                    f"model has {n_x} states and {n_u} x {n_x} gains",
                )

        self.commands = Inbox(
            session, keys, "cmd", Command, cap, delay_s=spec.faults.delay_s, check=check
        )
        self.beats = Inbox(session, keys, "heartbeat", Heartbeat, cap)
        self.clocks = {a: AgentClock() for a in self.ids}
        self.held: dict[str, Command | None] = {a: None for a in self.ids}
        self.held_since = {a: 0.0 for a in self.ids}  # plant time the held command came [s]
        self.states: dict[str, FloatArray] = {}
        self.commanded = {a: False for a in self.ids}
        self.max_lag_s = 0.0

    def is_alive(self, agent: str) -> bool:
        return bool(self.alive[self.ids.index(agent)])

    def publish(self, k: int) -> None:
        for a in self.ids:
            state = tuple(map(float, self.states[a]))
            odom = Odometry(a, k, self.plant.time, now_ns(), state, self.commanded[a])
            self.out.put("odom", odom)

    def wait_for_agents(self) -> bool:
        """Until every agent reports that it hears all the others (or the barrier timeout)."""

        def ready() -> bool:
            beats = [self.beats.latest(a) for a in self.ids]
            return all(b is not None and b.ready for b in beats)

        return self.beats.wait(ready, self.scenario.runtime.barrier_timeout_s)

    def run(self, report: WorldReport, conn: Any) -> None:
        """Step the plant until the run ends (or the launcher interrupts it, after a period);
        every period goes to `conn` as a `WorldTick` too."""
        self.states = self.plant.reset(seed=self.scenario.seed)
        report.times.append(self.plant.time)
        for a in self.ids:
            report.states[a].append(self.states[a].copy())
        status = ExitStatus.RUNNING
        k = 0
        self.publish(k)
        start_ns, start = now_ns(), time.monotonic()
        while not status.is_terminal:
            if self.rtf == 0:
                status = self._barrier_period(k)
            else:
                status = self._paced_period(k, start, start_ns)
            conn.send(WorldTick(k, report.times[k], {a: report.states[a][k] for a in self.ids}))
            k += 1
            self.plant_time.value = self.plant.time
            report.times.append(self.plant.time)
            for a in self.ids:
                report.states[a].append(self.states[a].copy())
            if not status.is_terminal and self.interrupt.is_set():
                status = ExitStatus.INTERRUPTED
            if not status.is_terminal:
                self.publish(k)
        report.exit_status = status

    def _barrier_period(self, k: int) -> ExitStatus:
        timeout = self.scenario.runtime.barrier_timeout_s
        deadline = time.monotonic() + timeout

        def arrived(a: str) -> bool:
            c = self.commands.latest(a)
            return c is not None and c.seq >= k

        def ready() -> bool:
            return all(arrived(a) or not self.is_alive(a) for a in self.ids)

        while not self.commands.wait(ready, _REPUBLISH_S):
            if time.monotonic() > deadline:
                for a in self.ids:
                    if self.is_alive(a) and not arrived(a):
                        self.clocks[a].barrier_timeouts += 1
                break
            self.publish(k)
        commands = {}
        for a in self.ids:
            c = self.commands.latest(a, max_seq=k)
            self.commanded[a] = c is not None and c.seq == k
            if self.commanded[a]:
                assert c is not None  # commanded says so
                self.clocks[a].commands += 1
                commands[a] = np.asarray(c.command, float)
            else:
                commands[a] = self.dynamics.brake_input(self.states[a])
                self.clocks[a].hold_periods += 1
        self.states, status, _ = self.plant.step(commands)
        return status

    def _paced_period(self, k: int, start: float, start_ns: int) -> ExitStatus:
        stale_s = self.scenario.runtime.stale_periods * self.dt
        status = ExitStatus.RUNNING
        held_brake = {a: False for a in self.ids}
        # A played-on command's feedback acts on the state at the period's start, as the
        # agent's plan and prediction assume (one input per period).
        at_start = dict(self.states)
        for _ in range(self.ticks):
            commands = {}
            for a in self.ids:
                self._take_newest(a, k, start_ns)
                c = self.held[a]
                if c is None or self.plant.time - self.held_since[a] > stale_s:
                    commands[a] = self.dynamics.brake_input(self.states[a])
                    held_brake[a] = True
                else:
                    # A braking command is a law, applied to the state at every tick.
                    state = self.states[a] if c.brake else at_start[a]
                    commands[a] = played_input(self.dynamics, c, k, state)
            self.states, status, _ = self.plant.step(commands)
            lag = (time.monotonic() - start) * self.rtf - self.plant.time
            self.max_lag_s = max(self.max_lag_s, lag)
            _sleep_until(start + self.plant.time / self.rtf)
            if status.is_terminal:
                break
        # The deadline is wall-clock: t_k + dt on the paced clock, whether or not the world
        # itself kept up (a lagging world must not make late commands look punctual).
        deadline_ns = start_ns + round((k + 1) * self.dt / self.rtf * 1e9)
        for a in self.ids:
            self._take_newest(a, k, start_ns)
            found = self.commands.latest_arrival(a, max_seq=k)
            on_time = found is not None and found[0].seq == k and found[1] <= deadline_ns
            self.commanded[a] = on_time
            if not on_time and self.is_alive(a):
                self.clocks[a].deadline_misses += 1
            self.clocks[a].hold_periods += held_brake[a]
        return status

    def _take_newest(self, a: str, k: int, start_ns: int) -> None:
        """Adopt agent a's newest command (for a period <= k) and account its lateness."""
        found = self.commands.latest_arrival(a, max_seq=k)
        if found is None:
            return
        c, visible_ns = found
        held = self.held[a]
        if held is not None and c.seq <= held.seq:
            return
        self.held[a], self.held_since[a] = c, self.plant.time
        clock = self.clocks[a]
        clock.commands += 1
        arrival_s = 1e-9 * (visible_ns - start_ns) * self.rtf
        lateness = arrival_s - (c.seq + 1) * self.dt
        if lateness > 0:
            clock.late_commands += 1
            clock.worst_lateness_s = max(clock.worst_lateness_s, lateness)


def _sleep_until(wall: float) -> None:
    remaining = wall - time.monotonic()
    if remaining > 0:
        time.sleep(remaining)


def world_main(spec: WorldSpec, conn: Any, plant_time: Any, alive: Any, interrupt: Any) -> None:
    """Process entry: wait for every agent's heartbeat, run the plant, report to `conn`; the
    run ends after the period in which `interrupt` (an Event) is set."""
    scenario = ScenarioConfig.model_validate(spec.scenario)
    config = run_session_config(spec.listen, [], scenario, WORLD, spec.run)
    with open_session(config) as session:
        world = _World(spec, session, plant_time, alive, interrupt)
        report = WorldReport.before_run(os.getpid(), world.ids, world.clocks)
        report.started = world.wait_for_agents()
        if report.started:
            world.run(report, conn)
        plant = world.plant
        report.pairs, report.goal_times = dict(plant.pairs), dict(plant.goal_times)
        report.path_length = dict(plant.path_length)
        report.max_lag_s = world.max_lag_s
        plant_report = getattr(plant, "report", None)
        report.plant = plant_report() if callable(plant_report) else {}
        topics = {"cmd": world.commands.stats, "heartbeat": world.beats.stats}
        topics.update(world.out.stats)
        report.topics = {name: s.as_dict() for name, s in topics.items()}
    conn.send(report)
    conn.close()
