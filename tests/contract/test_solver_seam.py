"""The solver seam: every controller a scenario can build, and the paper's stack the benchmarks
compare with, satisfies `Controller`, names its path by `SolverPath`, answers `replay` (ORCA and
the paper stack by saying they have nothing to solve again) and goes back to a `snapshot`; a
`PeriodProblem` refuses bad risk settings by name."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from conftest import require
from riskmpc.config import load_scenario, solver_path
from riskmpc.constraints.base import NeighbourForecast
from riskmpc.control.protocol import Controller, PeriodProblem
from riskmpc.runner import make_agent_controller, make_dynamics
from riskmpc.types import SolverPath, SolveStatus

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"

PATHS = {
    SolverPath.HALFSPACE: {},
    SolverPath.IPOPT: {"solver.nlp_solver": "ipopt"},
    SolverPath.FATROP: {"solver.nlp_solver": "fatrop"},
    SolverPath.ORCA: {"risk.mode": "orca"},
}


@pytest.mark.parametrize("path", list(PATHS), ids=str)
def test_every_controller_a_scenario_builds_meets_the_protocol_and_names_its_path(path):
    if path is SolverPath.ORCA:
        require("pyrvo")
    scenario = load_scenario(CROSSING, PATHS[path])
    controller = make_agent_controller(scenario, make_dynamics(scenario.model), "a2")
    assert isinstance(controller, Controller)
    assert solver_path(scenario) is path
    assert controller.solver_path is path
    assert str(np.array(controller.solver_path)) == path.value  # as the audit record stores it


def test_orca_says_it_has_no_solve_to_replay():
    require("pyrvo")
    scenario = load_scenario(CROSSING, {"risk.mode": "orca"})
    controller = make_agent_controller(scenario, make_dynamics(scenario.model))
    with pytest.raises(ValueError, match="no solve to repeat"):
        controller.replay({}, 0)


def _period(controller, scenario, agent_id="a2", gap=4.0):
    """A period of the crossing for `agent_id`: the other robot `gap` m ahead, coming closer."""
    dyn, T = controller.dynamics, controller.config.horizon
    me = next(a for a in scenario.agents if a.id == agent_id)
    start = np.asarray(me.start, float)
    goal = np.asarray(me.goal, float)
    heading = (goal - start) / np.linalg.norm(goal - start)
    ahead = start + gap * heading - heading * 0.1 * np.arange(1, T + 1)[:, None]
    rng = np.random.default_rng(0)
    n_s = scenario.risk.n_samples
    forecast = NeighbourForecast.of_box(
        ahead,
        np.ones(3),
        0.0,
        rng.normal(0.0, 0.05, (T, n_s, 3)),
        np.full((T, n_s), 1.0 / n_s),
    )
    risk = scenario.risk
    return PeriodProblem(
        dyn.hover_state(start),
        dyn.hover_state(goal),
        [forecast],
        risk.theta,
        risk.alpha,
        risk.d_min,
    )


# FATROP runs the same `MPCController` as IPOPT, and fails this period (as it fails many:
# docs/performance.md), which leaves its warm start equal to the cold one.
SNAPSHOT_PATHS = {
    "halfspace": {},
    "ipopt-pruned": {"solver.nlp_solver": "ipopt", "mpc.prune_neighbours": True},
    "ipopt": {"solver.nlp_solver": "ipopt", "mpc.prune_neighbours": False},
    "orca": {"risk.mode": "orca"},
}


def _paper_stack(scenario, dyn):
    require("do_mpc")
    from riskmpc.bench.paper_stack import PaperStackController

    return PaperStackController(
        dyn, scenario.mpc, scenario.solver, n_neighbours=1, n_samples=scenario.risk.n_samples
    )


def test_the_paper_stack_meets_the_protocol_and_refuses_to_replay():
    scenario = load_scenario(CROSSING)
    controller = _paper_stack(scenario, make_dynamics(scenario.model))
    assert isinstance(controller, Controller)
    assert controller.solver_path is SolverPath.PAPER_STACK
    with pytest.raises(ValueError, match="only answers the benchmark's problems"):
        controller.replay({}, 0)


@pytest.mark.parametrize("path", [*SNAPSHOT_PATHS, "paper-stack"])
def test_restore_takes_a_controller_back_to_its_snapshot(path):
    """Two controllers restored from one snapshot plan the next period alike, bit for bit; one
    left without it plans from another start (so the snapshot carries what the period uses)."""
    if path == "orca":
        require("pyrvo")
    scenario = load_scenario(CROSSING, SNAPSHOT_PATHS.get(path, {}))
    dyn = make_dynamics(scenario.model)

    def build():
        if path == "paper-stack":
            return _paper_stack(scenario, dyn)
        return make_agent_controller(scenario, dyn, "a2")

    first = build()
    problem = _period(first, scenario)
    solved = first.step(problem)
    assert solved.certified or (path == "paper-stack" and solved.status is SolveStatus.OK)
    saved = first.snapshot()
    later = dataclasses.replace(problem, x0=first.step(problem).states[1])
    first.restore(saved)
    again = first.step(later)
    other = build()
    other.restore(saved)
    moved = other.step(later)
    np.testing.assert_array_equal(again.command, moved.command)
    np.testing.assert_array_equal(again.record.initial_guess, moved.record.initial_guess)
    fresh = build().step(later)
    if path == "orca":  # ORCA keeps nothing: a fresh one is the same
        np.testing.assert_array_equal(fresh.command, moved.command)
    else:
        assert not np.array_equal(fresh.record.initial_guess, moved.record.initial_guess)


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("alpha", 0.0, r"\(0, 1\)"),
        ("alpha", 1.0, r"\(0, 1\)"),
        ("d_min", -0.1, ">= 0"),
        ("d_min", float("nan"), ">= 0"),
        ("theta", -1e-3, ">= 0"),
        ("theta", np.array([1e-3, np.inf]), ">= 0"),
    ],
)
def test_a_period_problem_names_the_field_it_rejects(field, value, allowed):
    risk = {"theta": 1e-3, "alpha": 0.1, "d_min": 0.3, field: value}
    with pytest.raises(ValueError, match=rf"PeriodProblem\.{field} must .*{allowed}"):
        PeriodProblem(np.zeros(12), np.zeros(12), [], **risk)


def test_the_nlp_path_refuses_a_theta_per_step_by_name():
    scenario = load_scenario(CROSSING, PATHS[SolverPath.IPOPT])
    controller = make_agent_controller(scenario, make_dynamics(scenario.model), "a2")
    problem = _period(controller, scenario)
    per_step = dataclasses.replace(problem, theta=np.full(controller.config.horizon, 1e-3))
    with pytest.raises(ValueError, match=r"PeriodProblem\.theta: the NLP path takes one number"):
        controller.step(per_step)
