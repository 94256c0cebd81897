"""What a run returns, whichever runtime ran it: the rollout and the run result.

Lockstep (`riskmpc.runtime.lockstep`) and zenoh (`riskmpc.runtime.launch`) both return a
`RunResult`; the zenoh runtime adds its record (latencies, deadline misses, faults) in `runtime`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskmpc.agent import Agent, AgentStep
from riskmpc.config import ScenarioConfig
from riskmpc.control.protocol import Controller
from riskmpc.sim.simulator import PairMetrics
from riskmpc.types import ExitStatus, FloatArray

__all__ = ["PeriodHook", "Rollout", "RunResult", "describe"]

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
        plant_report: What the plant reports beyond the contract (a physics plant's contact
            counts and instability; see `MujocoPlant.report`), JSON-ready; {} if nothing.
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


def describe(rollout: Rollout, scenario: ScenarioConfig) -> Rollout:
    """Note on a rollout what its metrics need of the scenario: goals, goal tolerance, budget."""
    rollout.goals = {a.id: np.asarray(a.goal, float) for a in scenario.agents}
    rollout.goal_tolerance = scenario.sim.goal_tolerance
    rollout.time_budget_s = scenario.mpc.time_budget_s
    return rollout


@dataclass(frozen=True)
class RunResult:
    """A finished run: its scenario, the rollout, the agents (with their controllers), its wall
    time [s] and its runtime record (`{"runtime": "lockstep"}`, or the zenoh runtime's)."""

    scenario: ScenarioConfig
    rollout: Rollout
    agents: dict[str, Agent]
    wall_time_s: float
    runtime: dict[str, Any] = field(default_factory=lambda: {"runtime": "lockstep"})

    @property
    def controllers(self) -> dict[str, Controller]:
        return {a: agent.controller for a, agent in self.agents.items()}
