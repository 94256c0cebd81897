"""The agent process: odometry and plans in over Zenoh, `Agent.step`, command and plan out.

The node steps once per odometry message of its own robot (the newest one; a slow controller
skips periods rather than falling behind). In barrier mode (real-time factor 0) it first waits
for the neighbours' odometry of the same period and for the plans they computed in the previous
one, so it sees exactly what the lockstep loop shows an agent. Otherwise it never waits on a
neighbour: a neighbour whose odometry or plan is older than `runtime.stale_periods` control
periods is stale, and its prediction falls back to constant velocity from its last odometry.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from riskmpc.agent import AgentStep, Observation, Sighting
from riskmpc.config import ScenarioConfig, Vector3
from riskmpc.prediction import SharedPlan
from riskmpc.ros2.mirror import mirror_for
from riskmpc.runner import build_agent, make_dynamics
from riskmpc.runtime.deadtime import DeadTime
from riskmpc.runtime.faults import Faults
from riskmpc.runtime.security import run_session_config
from riskmpc.runtime.transport import Inbox, Keys, Outbox, open_session
from riskmpc.types import Setting, SolveStatus
from riskmpc.wire.messages import BadMessage, Command, Heartbeat, Odometry, Plan, now_ns

__all__ = ["NodeReport", "NodeSpec", "StepReport", "node_main", "run_standalone"]

_HEARTBEAT_S = 0.2  # wall period of heartbeats while waiting for odometry
# Dead time [share of the period] above which an agent plans for a later period (deadtime.py):
# a command that comes within its own period acts in the rest of it, the previous plan played
# on with its feedback until then; compensating compute spikes as well made formation6 at
# real time collide (docs/runtime.md).
_COMPENSATE_ABOVE = 1.0
_MAX_PERIODS_AHEAD = 3


@dataclass(frozen=True)
class NodeSpec:
    """Everything an agent process needs; plain data (the scenario as JSON-ready dict)."""

    scenario: dict[str, Any]
    agent_id: str
    run: str
    listen: str
    connect: tuple[str, ...]
    faults: Faults
    incarnation: int = 0
    odom_from_ros2: bool = False  # own odometry from /riskmpc/<agent>/odom_in (runtime.ros2)


@dataclass(frozen=True)
class StepReport:
    """One control period of an agent, sent to the launcher for the run record."""

    agent_id: str
    step: AgentStep
    stale: tuple[str, ...]  # neighbours whose prediction fell back to constant velocity


@dataclass
class NodeReport:
    """An agent process's counters at exit."""

    agent_id: str
    pid: int
    incarnation: int
    steps: int = 0
    stale_periods: dict[str, int] = field(default_factory=dict)
    barrier_timeouts: int = 0
    dead_time_periods: int = 0  # the largest m: periods planned ahead (delay compensation)
    largest_dead_time_s: float = 0.0  # odometry latency x 2 + compute [plant s]
    topics: dict[str, dict[str, Any]] = field(default_factory=dict)
    odom_in: dict[str, int] = field(default_factory=dict)  # ROS 2 odometry taken, by outcome


def _fault_rngs(
    scenario: ScenarioConfig, agent_id: str, incarnation: int
) -> list[np.random.Generator]:
    """Drop decisions for odometry and plans: streams apart from `build_agents`' 2n noise ones.

    One per receiving topic, because each is drawn on its own Zenoh callback thread.
    """
    n = [a.id for a in scenario.agents].index(agent_id)
    key = (2 * len(scenario.agents) + n, incarnation)
    children = np.random.SeedSequence(scenario.seed, spawn_key=key).spawn(2)
    return [np.random.default_rng(c) for c in children]


class _Node:
    """The receive -> observe -> step -> publish loop of one agent (runs in `node_main`)."""

    def __init__(self, spec: NodeSpec, session: Any) -> None:
        self.scenario = scenario = ScenarioConfig.model_validate(spec.scenario)
        self.me, self.spec = spec.agent_id, spec
        self.dynamics = make_dynamics(scenario.model)
        self.agent, self.noise = build_agent(scenario, self.dynamics, self.me)
        self.dt = scenario.mpc.dt
        self.barrier = scenario.sim.real_time_factor == 0
        self.stale_after_s = scenario.runtime.stale_periods * self.dt
        self.neighbours = [a for a in scenario.agents if a.id != self.me]
        self.distributed = scenario.prediction.setting is Setting.DISTRIBUTED
        keys, cap = Keys(spec.run), scenario.runtime.max_message_bytes
        odom_rng, plan_rng = _fault_rngs(scenario, self.me, spec.incarnation)
        # The robot's own odometry is its onboard estimate: delayed like all, never lost.
        others = lambda agent: agent != self.me  # noqa: E731
        faults = spec.faults
        self.ros2 = mirror_for(session, scenario, self.dynamics, self.me)
        self.out = Outbox(session, keys, None if self.ros2 is None else self.ros2.publish)
        self.commanded_period = -1  # the newest period whose command went out
        n_x = self.dynamics.n_x

        def check(odom: Odometry) -> None:
            if len(odom.state) != n_x:
                raise BadMessage("wrong_shape", f"{len(odom.state)} states, the model has {n_x}")

        self.odom = Inbox(
            session,
            keys,
            "odom",
            Odometry,
            cap,
            faults.drop,
            faults.delay_s,
            odom_rng,
            droppable=others,
            check=check,
        )
        self.plans = Inbox(
            session,
            keys,
            "plan",
            Plan,
            cap,
            faults.drop,
            faults.delay_s,
            plan_rng,
            droppable=others,
        )
        self.beats = Inbox(session, keys, "heartbeat", Heartbeat, cap)
        self.report = NodeReport(self.me, os.getpid(), spec.incarnation)
        self.report.stale_periods = {a.id: 0 for a in self.neighbours}
        # Barrier mode has no dead time: every period waits for every command.
        compensate = scenario.runtime.delay_compensation and not self.barrier
        self.dead_time = DeadTime(
            self.dynamics,
            self.dt,
            _COMPENSATE_ABOVE if compensate else None,
            max_periods=_MAX_PERIODS_AHEAD,
        )
        self.compute_s = 0.0  # the last period's compute time [plant s]
        if spec.odom_from_ros2:
            if self.ros2 is None:
                raise ValueError("odom_from_ros2 needs runtime.ros2 (riskmpc agent --ros2)")
            self.ros2.take_odometry(
                self.me,
                commanded=lambda k: self.commanded_period == k - 1,
                forward=lambda odom: self.out.put("odom", odom),
            )

    def heartbeat(self, seq: int, stamp: float) -> None:
        ready = all(self.beats.latest(a.id) is not None for a in self.neighbours)
        beat = Heartbeat(self.me, seq, stamp, now_ns(), self.spec.incarnation, ready)
        self.out.put("heartbeat", beat)

    def next_odometry(self, last: int, stop: Any) -> Odometry | None:
        """Wait for own odometry newer than period `last`.

        None once `stop` is set, or when the world has been silent for longer than it ever
        waits itself (the barrier timeout): the run is over.
        """
        idle_s = self.scenario.runtime.barrier_timeout_s + 1.0
        silent_since = time.monotonic()
        while not stop.is_set():
            mine = self.odom.latest(self.me)
            if mine is not None and mine.seq > last:
                return mine
            self.odom.wait(lambda: self._newer(last), _HEARTBEAT_S)
            if last < 0 and not self._newer(last):
                self.heartbeat(0, 0.0)
            elif last >= 0 and time.monotonic() - silent_since > idle_s:
                return None
        return None

    def _newer(self, last: int) -> bool:
        mine = self.odom.latest(self.me)
        return mine is not None and mine.seq > last

    def wait_for_barrier(self, mine: Odometry, first: bool) -> None:
        """Barrier mode: neighbours' odometry of period k and the plans due from period k-1.

        A process that joins late (a restart) cannot have received the plans of the period
        before it subscribed, so on its first step it waits for odometry only.
        """
        k, timeout = mine.seq, self.scenario.runtime.barrier_timeout_s

        # A message lost to an injected drop counts as come: nothing more will arrive.
        def ready() -> bool:
            for a in self.neighbours:
                if self.odom.seen(a.id) < k:
                    return False
                odom = self.odom.latest(a.id)
                plan_due = self.distributed and k > 0 and not first
                plan_due = plan_due and odom is not None and odom.commanded
                # plan_due implies odom is not None
                if plan_due and cast(Odometry, odom).seq == k and self.plans.seen(a.id) < k - 1:
                    return False
            return True

        if not self.odom.wait(ready, timeout):
            self.report.barrier_timeouts += 1

    def observe(self, mine: Odometry, ahead: int = 0) -> tuple[Observation, tuple[str, ...]]:
        """The lockstep loop's observation, from the messages at hand; stale neighbours listed.

        With `ahead` = m > 0 (dead-time compensation) it is the observation of period k + m:
        the own state predicted there, each neighbour extrapolated there at constant velocity.
        """
        k, t, dyn = mine.seq, mine.stamp, self.dynamics
        # Barrier mode sees what lockstep shows: the plans of period k-1, even when a faster
        # neighbour has already sent its plan of period k.
        newest_plan = k - 1 if self.barrier else k
        sightings, stale = [], []
        for a in self.neighbours:
            odom = self.odom.latest(a.id, max_seq=k)
            if odom is None:  # nothing heard yet: at rest at its start, as the scenario says
                x = dyn.hover_state(np.asarray(a.start, float), a.start_yaw)
                age = np.inf
            else:
                x, age = np.asarray(odom.state, float), t - odom.stamp
            position, velocity = x[dyn.position_index], x[dyn.velocity_index]
            plan = self.plans.latest(a.id, max_seq=newest_plan) if self.distributed else None
            is_stale = age > self.stale_after_s or (
                self.distributed and k > 0 and (plan is None or t - plan.stamp > self.stale_after_s)
            )
            if is_stale:
                stale.append(a.id)
                self.report.stale_periods[a.id] += 1
                plan = None
            if np.isfinite(age) and (is_stale or ahead):  # constant velocity from its odometry
                position = position + (age + ahead * self.dt) * velocity
            shared = None if plan is None else SharedPlan(plan.seq, np.asarray(plan.positions))
            sightings.append(Sighting(a.id, x, a.shape_size, shared, position))
        state = self.dead_time.predict(np.asarray(mine.state, float), k, ahead)
        observation = Observation.perceived(k + ahead, state, sightings, dyn, self.noise)
        return observation, tuple(stale)

    def step(self, mine: Odometry) -> StepReport:
        started = time.perf_counter()
        rtf = self.scenario.sim.real_time_factor
        latency_s = 1e-9 * (now_ns() - mine.sent_ns) * rtf
        m = self.dead_time.plan_for(mine.seq, latency_s, self.compute_s) - mine.seq
        obs, stale = self.observe(mine, m)
        out = self.agent.step(obs)
        k, t = obs.step, mine.stamp + m * self.dt
        positions = cast(  # the rows of the (T + 1, 3) plan
            tuple[Vector3, ...], tuple(tuple(map(float, row)) for row in out.plan.positions)
        )
        self.out.put("plan", Plan(self.me, k, t, now_ns(), positions))
        self.out.put("cmd", command := _command(self.me, k, t, out.result))
        self.dead_time.sent(command)
        self.commanded_period = k
        self.heartbeat(mine.seq, mine.stamp)
        self.report.steps += 1
        self.compute_s = (time.perf_counter() - started) * rtf
        return StepReport(self.me, out, stale)

    def close_report(self) -> NodeReport:
        topics = {"odom": self.odom.stats, "plan": self.plans.stats, "heartbeat": self.beats.stats}
        for name, stats in self.out.stats.items():
            topics.setdefault(name, stats)
            topics[name].sent = stats.sent
        self.report.topics = {name: s.as_dict() for name, s in topics.items()}
        self.report.dead_time_periods = self.dead_time.largest_periods
        self.report.largest_dead_time_s = self.dead_time.largest_s
        if self.ros2 is not None:
            self.report.odom_in = dict(self.ros2.odom_in)
        return self.report


def _rows(array: Any) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(map(float, row)) for row in np.asarray(array, float))


def _command(agent: str, period: int, stamp: float, result: Any) -> Command:
    """The command message of a period: u(k), and the plan (inputs, states, feedback) after it."""
    gains = () if result.gains is None else _rows(result.gains.reshape(len(result.gains), -1))
    states = () if result.gains is None else _rows(result.states[: len(result.inputs)])
    brake = result.status is SolveStatus.FALLBACK_BRAKE and result.gains is None
    return Command(
        agent,
        period,
        stamp,
        now_ns(),
        tuple(map(float, result.command)),
        _rows(result.inputs),
        states,
        gains,
        brake,
    )


class _LastReport:
    """Stands in for the launcher's pipe in a node started on its own: keeps the final report."""

    def __init__(self) -> None:
        self.report: NodeReport | None = None

    def send(self, item: object) -> None:
        if isinstance(item, NodeReport):
            self.report = item

    def close(self) -> None:
        pass


def run_standalone(spec: NodeSpec) -> NodeReport:
    """Run one agent in this process (`riskmpc agent`) until the world falls silent or SIGTERM.

    Its steps are not collected (the launcher on the world's machine records the plant);
    the returned counters say what this node sent, received, dropped and found stale.
    """
    stop, sink = threading.Event(), _LastReport()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        node_main(spec, sink, stop)
    except KeyboardInterrupt:
        stop.set()
    finally:
        signal.signal(signal.SIGTERM, previous)
    if sink.report is None:
        raise RuntimeError(f"agent {spec.agent_id} stopped before it could report")
    return sink.report


def node_main(spec: NodeSpec, conn: Any, stop: Any) -> None:
    """Process entry: run one agent until `stop` is set; reports go to `conn`."""
    scenario = ScenarioConfig.model_validate(spec.scenario)
    config = run_session_config(spec.listen, spec.connect, scenario, spec.agent_id, spec.run)
    with open_session(config) as session:
        node = _Node(spec, session)
        last = -1
        while (mine := node.next_odometry(last, stop)) is not None:
            if node.barrier:
                node.wait_for_barrier(mine, first=last < 0)
            conn.send(node.step(mine))
            last = mine.seq
        conn.send(node.close_report())
    conn.close()
