"""The solver seam: what an agent asks of its controller, whichever solver path it runs.

`riskmpc.agent.Agent`, the run record and the runtimes use a controller only through this
protocol: the halfspace path (`HalfspaceController`, the default), the NLP (`MPCController`)
and the NLP with neighbour pruning (`PrunedController`) all satisfy it, and a new solver path
needs nothing else to fly.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from riskmpc.config import MPCConfig
from riskmpc.constraints.base import NeighbourForecast
from riskmpc.control.mpc import ControlResult
from riskmpc.dynamics import Dynamics
from riskmpc.types import FloatArray

__all__ = ["Controller"]


@runtime_checkable
class Controller(Protocol):
    """One robot's MPC: one `step` per control period, on its model and settings.

    Attributes:
        dynamics: The model it plans with.
        config: Its MPC settings (horizon T, dt, weights, time budget).
        n_neighbours: The neighbours it has slots for (None: any number).
        solver_path: "halfspace", "ipopt" or "fatrop": what the run record names it.
        constraint: The collision constraint, by `.name` ("drcvar", "deterministic").
    """

    @property
    def dynamics(self) -> Dynamics: ...

    @property
    def n_neighbours(self) -> int | None: ...

    @property
    def config(self) -> MPCConfig: ...

    @property
    def solver_path(self) -> str: ...

    @property
    def constraint(self) -> Any: ...

    def step(
        self,
        x0: FloatArray,
        goal_state: FloatArray,
        neighbours: list[NeighbourForecast],
        theta: Any,
        alpha: float,
        d_min: float,
    ) -> ControlResult:
        """Plan from state x0 (n_x,) towards goal_state (n_x,) around the neighbours' forecasts,
        with Wasserstein radius theta [m] (a number, or one per step l where the path takes
        it), CVaR level alpha and margin d_min [m]."""
        ...

    def reset(self) -> None:
        """Forget everything carried from period to period (warm starts, committed plans)."""
        ...
