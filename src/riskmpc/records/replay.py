"""Re-solve one recorded MPC step from its audit record and compare with what was recorded.

On the NLP path this is the recorded NLP solved again from its recorded initial guess; on the
halfspace path, the recorded period planned again from its data and reference (no time budget).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from riskmpc.config import ScenarioConfig
from riskmpc.records.run_dir import load_audit, load_summary
from riskmpc.runner import make_agent_controller, make_controller, make_dynamics

if TYPE_CHECKING:
    from riskmpc.control.halfspace import HalfspaceController

__all__ = ["ReplayResult", "replay_step"]


@dataclass(frozen=True)
class ReplayResult:
    """Recorded versus re-solved outcome of one step.

    Attributes:
        agent_id, step: Which solve.
        recorded_status, replayed_status: Solve status then and now.
        max_solution_difference: Largest absolute difference of the primal vectors.
        max_position_difference_m: Largest difference of the planned positions [m]
            (NaN when either solve was rejected).
        solve_time_s: Wall time of the re-solve [s].
    """

    agent_id: str
    step: int
    recorded_status: str
    replayed_status: str
    max_solution_difference: float
    max_position_difference_m: float
    solve_time_s: float


def replay_step(run_dir: str | os.PathLike[str], agent_id: str, step: int) -> ReplayResult:
    """Rebuild agent `agent_id`'s controller from the run's scenario and re-solve step `step`."""
    scenario = ScenarioConfig.model_validate(load_summary(run_dir)["scenario"])
    audit = load_audit(run_dir, agent_id)
    n_steps = audit["params"].shape[0]
    if not 0 <= step < n_steps:
        raise ValueError(f"step must be in [0, {n_steps - 1}] for agent '{agent_id}', got {step}")
    dynamics = make_dynamics(scenario.model)
    if str(audit["solver_path"]) == "orca":
        raise ValueError(
            "replay: an ORCA run has no solve to repeat (its record holds the state and the "
            "velocity set-point of each period)"
        )
    if str(audit["solver_path"]) == "halfspace":
        # The record holds the period's data and the reference it continued: plan again.
        controller = make_agent_controller(scenario, dynamics)
        params, guess = audit["params"][step], audit["initial_guess"][step]
        # The scenario's solver path is the recorded one: make_agent_controller built a
        # HalfspaceController.
        result = cast("HalfspaceController", controller).replay(
            params[~np.isnan(params)], guess[~np.isnan(guess)]
        )
        solution = audit["solution"][step]
        recorded_solution = solution[~np.isnan(solution)]
    else:
        # The NLP had slots for the neighbours that were not pruned at this step.
        n_active = int(audit["active"][step].sum())
        controller = make_controller(scenario, dynamics, n_active)
        n_p, n_x = controller.parameter_layout.size, controller.variable_layout.size
        result = controller.solve(audit["params"][step, :n_p], audit["initial_guess"][step, :n_x])
        recorded_solution = audit["solution"][step, :n_x]
    solution_diff = float(np.max(np.abs(result.record.solution - recorded_solution)))
    recorded = str(audit["status"][step])
    both_ok = recorded == "ok" and result.status.value == "ok"
    pos = controller.dynamics.position_index
    position_diff = (
        float(np.max(np.abs(result.states[:, pos] - audit["planned_positions"][step])))
        if both_ok
        else float("nan")
    )
    return ReplayResult(
        agent_id,
        step,
        recorded,
        result.status.value,
        solution_diff,
        position_diff,
        result.solve_time_s,
    )
