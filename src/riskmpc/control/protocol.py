"""The solver seam: what an agent asks of its controller, whichever solver path it runs, and
what every path returns (`ControlResult`, `SolveRecord`) and shares (`stage_weights`).

A period asks one `PeriodProblem` of a controller. `riskmpc.agent.Agent`, the run record, the
runtimes and the benchmarks use a controller only through this protocol: the halfspace path
(`HalfspaceController`, the default), the NLP (`MPCController`), the NLP with neighbour
pruning (`PrunedController`) and the ORCA baseline all satisfy it, and a new solver path needs
nothing else to fly. The paper's own stack (`riskmpc.bench.paper_stack`), which the benchmarks
compare against, takes the same `PeriodProblem`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from riskmpc.config import MPCConfig
from riskmpc.constraints.base import NeighbourForecast
from riskmpc.dynamics import Dynamics
from riskmpc.types import FloatArray, SolverPath, SolveStatus

__all__ = ["ControlResult", "Controller", "PeriodProblem", "SolveRecord", "stage_weights"]


@dataclass(frozen=True)
class PeriodProblem:
    """What one control period asks of a controller: paper eq. OCP at time k.

    Attributes:
        x0: The robot's state x_i(k), (n_x,).
        goal_state: The reference state x_ref it steers to, (n_x,).
        neighbours: The neighbours' forecasts (centres, shapes, error samples), in the order of
            the controller's slots.
        theta: Wasserstein radius theta [m]: one number, or one per step l = 1..T, (T,),
            where the path takes it (the calibrated radius, `riskmpc.calibrated`).
        alpha: CVaR level alpha in (0, 1).
        d_min: Safety margin d_min [m], >= 0.

    Raises:
        ValueError: alpha outside (0, 1), d_min or theta negative or not finite; the message
            names the field.
    """

    x0: FloatArray
    goal_state: FloatArray
    neighbours: Sequence[NeighbourForecast]
    theta: float | FloatArray
    alpha: float
    d_min: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "neighbours", tuple(self.neighbours))
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f"PeriodProblem.alpha must be in (0, 1), got {self.alpha!r}")
        if not (math.isfinite(self.d_min) and self.d_min >= 0.0):
            raise ValueError(f"PeriodProblem.d_min must be finite and >= 0 [m], got {self.d_min!r}")
        theta = np.asarray(self.theta, float)
        if not (np.all(np.isfinite(theta)) and np.all(theta >= 0.0)):
            raise ValueError(
                f"PeriodProblem.theta must be finite and >= 0 [m] (one number or one per "
                f"step), got {self.theta!r}"
            )

    def scalar_theta(self, path: str) -> float:
        """theta as one number, for a path that takes no theta per step.

        Raises:
            ValueError: theta is one per step.
        """
        if np.ndim(self.theta) > 0:
            raise ValueError(
                f"PeriodProblem.theta: the {path} path takes one number, not one per step"
            )
        return float(self.theta)

    def with_neighbours(self, neighbours: Sequence[NeighbourForecast]) -> PeriodProblem:
        """The same period around other forecasts (a subset, for neighbour pruning)."""
        return dataclasses.replace(self, neighbours=tuple(neighbours))


@dataclass(frozen=True)
class SolveRecord:
    """What one solve was given and returned, enough to re-run it bit for bit."""

    params: FloatArray  # the NLP parameter vector p
    initial_guess: FloatArray  # the warm start x0 handed to IPOPT
    solution: FloatArray  # the returned primal vector (NaN-free only when status is OK)


@dataclass(frozen=True)
class ControlResult:
    """The outcome of one control period.

    Attributes:
        command: Input to apply now, (n_u,).
        states: The plan x_i(k+l|k), l = 0..T, (T+1, n_x); after a fallback, the plan in force.
        inputs: Planned inputs u_i(k+l|k), l = 0..T-1, (T, n_u).
        status: OK, or which fallback produced the command.
        solver_status: The solver's return status text (IPOPT's, or the halfspace path's).
        solve_time_s: Wall time of the solve [s].
        iterations: The solver's iterations: IPOPT's (NLP paths), or DAQP's summed over the
            period's QPs (halfspace path).
        max_violation: Largest constraint or bound violation of the returned point.
        record: Inputs and outputs of the solve, for the audit record and replay.
        active_neighbours: Which of the agent's neighbours had constraints in the NLP (the
            others were pruned and checked); None when the controller had no choice.
        pruning_resolves: Solves repeated this period because a plan came too close to a
            pruned neighbour (which was then constrained).
        certified: The applied plan passes a check of the paper's constraint against this
            period's predictions: an accepted solve, or a fallback plan that was checked.
        gains: Feedback along the plan, u_l = inputs_l + gains_l (x - states_l), (T, n_u, n_x):
            how the plan was rolled out (halfspace path). None: no such feedback (the NLP
            path's open-loop plan, or the model's braking law, which is a feedback of its own).
        failures: Numerical failures of the period by kind (a QP, a linearisation or rollout
            that diverged, a projection that did not solve, ...), each handled by the fallback
            chain; empty when there were none.
        budget_cut: The time budget stopped the period before it had tried everything.
        full_neighbours: Whose data the agent's record keeps in full (None: every
            neighbour's); the others entered by their closed-form bounds, which `record.params`
            holds.
        qp_time_max_s: Wall time of the period's longest QP [s] (halfspace path; 0: none),
            the yardstick of the hard time budget: a period may overrun it by one QP.
        qps: QPs solved this period (halfspace path; 0 on the others).
    """

    command: FloatArray
    states: FloatArray
    inputs: FloatArray
    status: SolveStatus
    solver_status: str
    solve_time_s: float
    iterations: int
    max_violation: float
    record: SolveRecord
    active_neighbours: tuple[int, ...] | None = None
    pruning_resolves: int = 0
    certified: bool = False
    gains: FloatArray | None = None
    failures: dict[str, int] = field(default_factory=dict)
    budget_cut: bool = False
    full_neighbours: tuple[int, ...] | None = None
    qp_time_max_s: float = 0.0
    qps: int = 0


def stage_weights(dynamics: Dynamics, mpc: MPCConfig) -> tuple[FloatArray, FloatArray]:
    """Diagonals of Q and R of the stage cost (paper eq. stagecost).

    R is scaled by each input's range so that its units do not matter.
    """
    q = np.full(dynamics.n_x, mpc.attitude_weight)
    q[dynamics.position_index] = mpc.position_weight
    if mpc.altitude_weight is not None:
        q[dynamics.position_index.start + 2] = mpc.altitude_weight
    q[dynamics.velocity_index] = mpc.velocity_weight
    if "psi" in dynamics.state_names:
        q[dynamics.state_names.index("psi")] = mpc.heading_weight
    span = dynamics.u_ub - dynamics.u_lb
    span = np.where(np.isfinite(span), span, 1.0)
    return q, mpc.input_weight / span**2


@runtime_checkable
class Controller(Protocol):
    """One robot's MPC: one `step` per control period, on its model and settings.

    Attributes:
        dynamics: The model it plans with.
        config: Its MPC settings (horizon T, dt, weights, time budget).
        n_neighbours: The neighbours it has slots for (None: any number).
        solver_path: The path it runs, as the run record names it.
        constraint: The collision constraint, by `.name` ("drcvar", "deterministic").
    """

    @property
    def dynamics(self) -> Dynamics: ...

    @property
    def n_neighbours(self) -> int | None: ...

    @property
    def config(self) -> MPCConfig: ...

    @property
    def solver_path(self) -> SolverPath: ...

    @property
    def constraint(self) -> Any: ...

    def step(self, problem: PeriodProblem) -> ControlResult:
        """Plan this period: from `problem.x0` towards `problem.goal_state` around the
        neighbours' forecasts, and return the command and the plan in force."""
        ...

    def replay(self, audit: Mapping[str, FloatArray], step: int) -> ControlResult:
        """Solve recorded period `step` again from this controller's audit record
        (`riskmpc.records.run_dir.load_audit`), without a time budget; the result's
        `record.solution` compares with the first entries of `audit["solution"][step]`.

        Raises:
            ValueError: The path has no solve to repeat (ORCA).
        """
        ...

    def reset(self) -> None:
        """Forget everything carried from period to period (warm starts, committed plans)."""
        ...

    def snapshot(self) -> object:
        """What the controller carries from period to period (warm start, committed plan), as
        an opaque value for `restore`."""
        ...

    def restore(self, state: object) -> None:
        """Carry on from a `snapshot` of this controller, as if the periods since had not run."""
        ...
