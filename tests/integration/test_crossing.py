"""Two-agent crossings end to end: no collision, audited risk bounds, replay, CLI outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.config import load_scenario
from riskmpc.geometry import Polytope
from riskmpc.record import load_audit, save_run
from riskmpc.replay import replay_step
from riskmpc.risk import worst_case_cvar
from riskmpc.runner import run_scenario
from riskmpc.sim.metrics import summarize
from riskmpc.types import ExitStatus

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = {"model.kind": "double_integrator", "mpc.horizon": 10, "risk.n_samples": 5}
IPOPT = {**FAST, "solver.nlp_solver": "ipopt"}
# Replays compare against the recorded plan: a period the time budget cut short (under load)
# would plan more candidates when replayed without one.
NO_BUDGET = {"mpc.time_budget_s": 10.0}


def _saved_run(tmp_path_factory, overrides):
    scenario = load_scenario(CROSSING, overrides)
    result = run_scenario(scenario)
    out = tmp_path_factory.mktemp("run")
    save_run(out, scenario, result.rollout, result.controllers, summarize(result.rollout))
    return scenario, result, out


@pytest.fixture(scope="module")
def distributed_run(tmp_path_factory):
    return _saved_run(tmp_path_factory, {**FAST, **NO_BUDGET})


@pytest.fixture(scope="module")
def decentralized_run(tmp_path_factory):
    return _saved_run(
        tmp_path_factory, {**FAST, **NO_BUDGET, "prediction.setting": "decentralized"}
    )


@pytest.fixture(scope="module")
def ipopt_run(tmp_path_factory):
    return _saved_run(tmp_path_factory, IPOPT)


def _assert_safe_crossing(result):
    rollout = result.rollout
    assert rollout.exit_status is ExitStatus.GOAL_REACHED
    assert not rollout.collided
    assert rollout.min_pairwise_distance() > 0.0
    for a, spec in zip(rollout.states, result.scenario.agents, strict=True):
        final = rollout.state_array(a)[-1, :3]
        assert np.linalg.norm(final - np.asarray(spec.goal)) <= result.scenario.sim.goal_tolerance


@pytest.mark.parametrize("run", ["distributed_run", "decentralized_run", "ipopt_run"])
def test_double_integrator_crossing_is_safe(run, request):
    _assert_safe_crossing(request.getfixturevalue(run)[1])


def test_halfspace_path_applies_only_certified_plans(distributed_run, decentralized_run):
    for _, result, _ in (distributed_run, decentralized_run):
        for steps in result.rollout.steps.values():
            assert all(s.result.certified for s in steps)
            assert {s.result.solver_status.split(":")[0] for s in steps} <= {
                "certified",
                "fallback",
            }


def test_deterministic_baseline_runs_with_the_scenarios_sample_size():
    scenario = load_scenario(CROSSING, {**FAST, "risk.mode": "deterministic"})
    assert scenario.risk.n_samples == 5
    result = run_scenario(scenario)
    assert result.rollout.exit_status is not ExitStatus.RUNNING
    assert result.controllers["a1"].constraint.name == "deterministic"


def test_quadrotor_crossing_at_a_short_horizon_is_safe():
    scenario = load_scenario(CROSSING, {"mpc.horizon": 12, "risk.n_samples": 5})
    _assert_safe_crossing(run_scenario(scenario))


@pytest.fixture(scope="module")
def pruned_run(tmp_path_factory):
    # Pruned, the robots see each other late and end up braking face to face (the checked
    # fallback), so the run is cut at 5 s: enough for steps with and without the neighbour.
    return _saved_run(
        tmp_path_factory, {**IPOPT, "mpc.prune_neighbours": True, "sim.t_final": 5.0}
    )


@pytest.mark.parametrize("run", ["distributed_run", "decentralized_run", "ipopt_run", "pruned_run"])
def test_every_solved_plan_in_the_audit_record_meets_the_worst_case_cvar_bound(run, request):
    """Both solver paths and settings; with pruning, a pruned neighbour was only checked."""
    scenario, _, out = request.getfixturevalue(run)
    checked = 0
    pruned = [~load_audit(out, agent)["active"][:, 0] for agent in ("a1", "a2")]
    if scenario.mpc.prune_neighbours:
        assert all(p.any() and not p.all() for p in pruned)  # both paths are exercised
    else:
        assert not any(p.any() for p in pruned)
    for agent in ("a1", "a2"):
        audit = load_audit(out, agent)
        for k in np.flatnonzero(audit["certified"]):
            shape = Polytope(audit["A"][k, 0], audit["b"][k, 0])
            for l in range(scenario.mpc.horizon):
                bound = worst_case_cvar(
                    audit["planned_positions"][k, l + 1],
                    shape,
                    audit["predicted_positions"][k, 0, l],
                    audit["samples"][k, 0, l],
                    float(audit["alpha"][k]),
                    float(audit["theta"][k, 0, l]),
                    float(audit["d_min"][k]),
                    weights=audit["weights"][k, 0, l],
                )
                assert bound <= 1e-5, (agent, k, l, bound)
                checked += 1
    assert checked > 100
    # The samples are real: the run learnt non-zero errors and used theta > 0 for them.
    assert np.abs(audit["samples"]).max() > 1e-3
    assert audit["theta"].max() == pytest.approx(scenario.risk.theta)


@pytest.mark.parametrize("run", ["distributed_run", "ipopt_run", "pruned_run"])
def test_replay_reproduces_a_recorded_solve(run, request):
    _, result, out = request.getfixturevalue(run)
    steps = result.rollout.steps["a1"]
    # In the pruned run: one step without and one with the neighbour's constraint.
    picks = {
        not s.result.active_neighbours: k
        for k, s in enumerate(steps)
        if s.result.status.value == "ok"
    }
    for k in picks.values():
        replay = replay_step(out, "a1", k)
        assert replay.recorded_status == replay.replayed_status == "ok"
        assert replay.max_solution_difference <= 1e-9
        assert replay.max_position_difference_m <= 1e-9


def test_replay_rejects_unknown_agents_and_steps(distributed_run):
    out = distributed_run[2]
    with pytest.raises(FileNotFoundError, match="available: \\['a1', 'a2'\\]"):
        replay_step(out, "zz", 0)
    with pytest.raises(ValueError, match="step must be in"):
        replay_step(out, "a1", 10_000)


def test_cli_run_writes_figures_summary_and_versions(tmp_path):
    out = tmp_path / "run"
    args = [
        "run",
        str(CROSSING),
        "--out",
        str(out),
        "--horizon",
        "10",
        "--samples",
        "3",
        "--set",
        "model.kind=double_integrator",
        "--no-progress",
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "collision: False" in result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == "goal_reached"
    assert summary["scenario"]["mpc"]["horizon"] == 10
    assert summary["versions"]["casadi"] != "not installed"
    for name in (
        "trajectory.png",
        "trajectory.svg",
        "prediction_errors.png",
        "steps.parquet",
        "audit_a1.npz",
        "audit_a2.npz",
    ):
        assert (out / name).stat().st_size > 0, name
