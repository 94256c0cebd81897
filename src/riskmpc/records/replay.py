"""Re-solve one recorded MPC step from its audit record and compare with what was recorded.

On the NLP path this is the recorded NLP solved again from its recorded initial guess; on the
halfspace path, the recorded period planned again from its data and reference (no time budget).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from riskmpc.config import ScenarioConfig
from riskmpc.records.run_dir import load_audit, load_summary
from riskmpc.runner import make_agent_controller, make_dynamics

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
    controller = make_agent_controller(scenario, dynamics, agent_id)
    result = controller.replay(audit, step)
    recorded_solution = audit["solution"][step, : result.record.solution.size]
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
