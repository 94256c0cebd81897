"""The plant seam: who integrates the robots between control instants.

Every plant (the numerical simulator here; a physics engine as an extra) satisfies `Plant`,
so the lockstep loop, the multi-process runtime and the experiments never ask which one runs.
The contract is Gymnasium's reset/step, for a team of robots keyed by agent id:

    states = plant.reset(seed=seed)
    while True:
        states, status, info = plant.step({agent_id: command, ...})
        if status.is_terminal:
            break

A plant owns collision detection and the per-pair metrics, because only it sees the robots
between control instants (every plant step, 1 ms); both built-in plants compute them with
`riskmpc.sim.monitor.RunMonitor`. Beyond the contract, a plant may offer `report() -> dict`
(JSON-ready: physics contacts, obstacle distances, instability), which the lockstep loop keeps
in `Rollout.plant_report` and the run summary under "plant".
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from riskmpc.config import AgentConfig
from riskmpc.dynamics import Dynamics
from riskmpc.sim.simulator import PairMetrics, StepInfo
from riskmpc.types import ExitStatus, FloatArray

__all__ = ["Plant"]


@runtime_checkable
class Plant(Protocol):
    """A multi-robot plant stepped at the control period under zero-order-hold commands.

    Attributes:
        dynamics: The MPC's model; states exchanged through the seam use its layout
            (position in 0..2, velocity in 3..5, `dynamics.yaw(x)` gives the heading).
        agents: The robots, in a fixed order.
        control_dt: Control period [s]; one `step` advances the plant by it.
        time: Plant time after the last step [s].
        pairs: Closest approach per unordered pair (a, b) of agent ids, a before b in `agents`.
        goal_times: Per agent, the time its goal was reached and held [s], None if not (now).
        path_length: Per agent, the distance travelled [m].
    """

    dynamics: Dynamics
    agents: list[AgentConfig]
    control_dt: float
    time: float

    # Read-only: the plants expose the metrics as properties (`MonitoredPlant`).
    @property
    def pairs(self) -> dict[tuple[str, str], PairMetrics]: ...

    @property
    def goal_times(self) -> dict[str, float | None]: ...

    @property
    def path_length(self) -> dict[str, float]: ...

    def reset(self, seed: int | None = None) -> dict[str, FloatArray]:
        """Put every robot at rest at its start; returns the true states (n_x,) per agent."""
        ...

    def step(
        self, commands: dict[str, FloatArray]
    ) -> tuple[dict[str, FloatArray], ExitStatus, StepInfo]:
        """Hold each agent's command (n_u,) for one control period; states, status and info."""
        ...
