"""Numerical simulator: every agent's nonlinear plant at 1 ms under zero-order hold; collisions.

The simulator steps plants and checks geometry; it never calls a solver.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from riskmpc.config import AgentConfig, SimConfig, WorldConfig
from riskmpc.dynamics import Dynamics, simulate_zoh
from riskmpc.sim.monitor import (
    MonitoredPlant,
    PairMetrics,
    RunMonitor,
    StepInfo,
    checked_commands,
)
from riskmpc.types import ExitStatus, FloatArray

__all__ = ["NumericalSimulator", "PairMetrics", "StepInfo"]


class NumericalSimulator(MonitoredPlant):
    """Synchronous multi-agent simulator (paper Sec. III: 1 ms plant, 0.1 s ZOH).

    The plant is the MPC's own model; collisions and metrics come from `RunMonitor`. The floor
    is not a plant here (robots can fly through it); `world` gives the static obstacles.
    """

    def __init__(
        self,
        dynamics: Dynamics,
        agents: list[AgentConfig],
        sim: SimConfig,
        control_dt: float,
        world: WorldConfig | None = None,
    ) -> None:
        self.dynamics = dynamics
        self.agents = list(agents)
        self.config = sim
        self.control_dt = control_dt
        self.ids = [a.id for a in agents]
        self.states: dict[str, FloatArray] = {}
        self.time = 0.0
        self._monitor = RunMonitor(dynamics, self.agents, sim, (world or WorldConfig()).obstacles)

    def report(self) -> dict[str, Any]:
        """Beyond the contract, JSON-ready: the obstacle metrics, if there are obstacles."""
        return self._monitor.report()

    def reset(self, seed: int | None = None) -> dict[str, FloatArray]:
        """Place every agent at rest at its start; returns the true states.

        `seed` is accepted for the common simulator contract; the numerical plant is noise-free.
        """
        del seed
        self.time = 0.0
        self.states = {
            a.id: self.dynamics.hover_state(np.asarray(a.start, float), a.start_yaw)
            for a in self.agents
        }
        self._monitor.reset(self.states)
        return dict(self.states)

    def step(
        self, commands: dict[str, FloatArray]
    ) -> tuple[dict[str, FloatArray], ExitStatus, StepInfo]:
        """Hold each command for one control period while the plants integrate at plant_dt.

        Raises:
            CommandError: a command is missing, not finite or out of range (names the agent).
        """
        inputs = checked_commands(self.dynamics, self.ids, commands)
        trajectories = {}
        for a in self.ids:
            traj = simulate_zoh(
                self.dynamics, self.states[a], inputs[a], self.control_dt, self.config.plant_dt
            )
            trajectories[a] = traj
            self.states[a] = traj[-1].copy()
        n = next(iter(trajectories.values())).shape[0]
        times = self.time + np.linspace(0.0, self.control_dt, n)
        self.time = float(times[-1])
        status = self._monitor.update(trajectories, times)
        return dict(self.states), status, StepInfo(self.time, trajectories)
