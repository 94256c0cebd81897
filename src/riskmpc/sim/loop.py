"""The closed loop: observe (with noise) -> agents step -> simulator steps -> record."""

from __future__ import annotations

import gc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskmpc.agent import Agent, AgentStep, NeighbourObservation, Observation
from riskmpc.prediction import NoNoise, SharedPlan
from riskmpc.sim.plant import Plant
from riskmpc.sim.simulator import PairMetrics
from riskmpc.types import ExitStatus, FloatArray, Setting

__all__ = ["PeriodHook", "Rollout", "run_closed_loop"]

# (k, t_k [s], every agent's state at t_k, the step each took there)
PeriodHook = Callable[[int, float, Mapping[str, FloatArray], Mapping[str, AgentStep]], None]


@dataclass
class Rollout:
    """Everything a closed-loop run produced, in memory.

    Attributes:
        times: Control instants [s], (n_steps+1,).
        states: Per agent, true states at the control instants, (n_steps+1, n_x).
        steps: Per agent, the AgentStep of every control period (n_steps entries).
        exit_status: Why the run ended.
        pairs: Closest approach per unordered pair (1 ms resolution).
        goal_times: Per agent, time the goal was reached [s] (None if never).
        path_length: Per agent, travelled distance [m].
        plant_report: What the plant reports beyond the contract (a physics backend's contact
            counts and instability; see `MujocoSimulator.report`), JSON-ready; {} if nothing.
        error: With exit status ERROR, the exception that ended the run ("Type: message").
        goals: Per agent, its goal position [m], (3,) (for the deadlock metric; {}: unknown).
        goal_tolerance: The distance [m] within which a goal counts as reached (None: unknown).
        time_budget_s: The controllers' time budget per period [s] (None: unknown).
    """

    times: list[float] = field(default_factory=list)
    states: dict[str, list[FloatArray]] = field(default_factory=dict)
    steps: dict[str, list[AgentStep]] = field(default_factory=dict)
    exit_status: ExitStatus = ExitStatus.RUNNING
    pairs: dict[tuple[str, str], PairMetrics] = field(default_factory=dict)
    goal_times: dict[str, float | None] = field(default_factory=dict)
    path_length: dict[str, float] = field(default_factory=dict)
    plant_report: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    goals: dict[str, FloatArray] = field(default_factory=dict)
    goal_tolerance: float | None = None
    time_budget_s: float | None = None

    @property
    def collided(self) -> bool:
        return self.exit_status is ExitStatus.COLLISION

    def min_pairwise_distance(self) -> float:
        """Smallest point-to-shape distance over all pairs [m]."""
        return min(p.point_to_shape for p in self.pairs.values())

    def state_array(self, agent_id: str) -> FloatArray:
        return np.asarray(self.states[agent_id])


def _observe(
    k: int,
    me: str,
    states: Mapping[str, FloatArray],
    sim: Plant,
    plans: Mapping[str, SharedPlan],
    setting: Setting,
    noise,
) -> Observation:
    dyn = sim.dynamics
    neighbours = []
    for a in sim.agents:
        if a.id == me:
            continue
        plan = plans.get(a.id) if setting is Setting.DISTRIBUTED else None
        neighbours.append(
            NeighbourObservation.perceived(
                a.id, states[a.id], dyn, a.shape_size, noise, plan, step=k
            )
        )
    return Observation(k, states[me].copy(), tuple(neighbours))


def run_closed_loop(
    sim: Plant,
    agents: Mapping[str, Agent],
    setting: Setting,
    observation_noise: Mapping[str, object] | None = None,
    seed: int = 0,
    on_step: Callable[[int, float], None] | None = None,
    stop: Callable[[], bool] | None = None,
    on_period: PeriodHook | None = None,
) -> Rollout:
    """Run until every agent is at its goal, a collision, the time limit, or an exception.

    An exception in a period ends the run with exit status ERROR and `Rollout.error` set; the
    periods before it are kept whole (no agent has a step more than the others). When `stop()`
    turns true (checked after every period; `riskmpc run` sets it on SIGINT or SIGTERM), the run
    ends there with exit status INTERRUPTED.

    All agents solve synchronously: at step k each receives the plans its neighbours broadcast
    at step k-1 (distributed setting), as in the paper's ROS setup.

    Args:
        sim: The simulator (reset here).
        agents: One Agent per simulated robot id.
        setting: Distributed (plans are shared) or decentralized (no communication).
        observation_noise: Per agent, noise on what it perceives of the others (NoNoise default).
        seed: Passed to `sim.reset`.
        on_step: Called with (step, time) after every period (progress bars).
        stop: Asked after every period whether to end the run there (see above).
        on_period: Called after every period with (k, t_k, the states at t_k, the steps taken
            there), e.g. `riskmpc.journal.Journal.period`.
    """
    noise = {a: (observation_noise or {}).get(a, NoNoise()) for a in agents}
    states = sim.reset(seed=seed)
    rollout = Rollout(times=[sim.time], states={a: [states[a].copy()] for a in agents})
    rollout.steps = {a: [] for a in agents}
    plans: dict[str, SharedPlan] = {}
    k, status = 0, ExitStatus.RUNNING
    try:
        while True:
            outputs = {
                a: agent.step(_observe(k, a, states, sim, plans, setting, noise[a]))
                for a, agent in agents.items()
            }
            if on_period is not None:
                on_period(k, rollout.times[k], states, outputs)
            states, status, info = sim.step({a: out.result.command for a, out in outputs.items()})
            plans = {a: out.plan for a, out in outputs.items()}
            for a, out in outputs.items():
                rollout.steps[a].append(out)
                rollout.states[a].append(states[a].copy())
            rollout.times.append(info.time)
            # What the run keeps grows with every period; left to the cyclic collector, its
            # full passes over it would land inside the agents' timed periods (100 ms with a
            # swarm). Frozen, the kept objects are no longer traversed.
            gc.freeze()
            k += 1
            if on_step is not None:
                on_step(k, info.time)
            if status.is_terminal:
                break
            if stop is not None and stop():
                status = ExitStatus.INTERRUPTED
                rollout.error = "stopped by SIGINT or SIGTERM"
                break
    # A bug must not lose the run: everything up to the last whole period is kept, and the
    # status says why it ended. KeyboardInterrupt and SystemExit still stop it at once.
    except Exception as exc:
        status = ExitStatus.ERROR
        rollout.error = f"{type(exc).__name__}: {exc}"

    finally:
        gc.unfreeze()  # what the run leaves behind may be collected again
    rollout.exit_status = status
    rollout.pairs = dict(sim.pairs)
    rollout.goal_times = dict(sim.goal_times)
    rollout.path_length = dict(sim.path_length)
    # `report` is optional beyond the Plant contract: only physics backends have more to say.
    report = getattr(sim, "report", None)
    rollout.plant_report = report() if callable(report) else {}
    return rollout
