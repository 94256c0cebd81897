"""Two-agent crossings end to end: no collision, audited risk bounds, replay, CLI outputs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.config import load_scenario
from riskmpc.geometry import Polytope
from riskmpc.records.metrics import summarize
from riskmpc.records.replay import replay_step
from riskmpc.records.run_dir import load_audit, save_run
from riskmpc.risk import worst_case_cvar
from riskmpc.runner import make_dynamics
from riskmpc.runtime.lockstep import run_scenario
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
    # The detector's 1 ms minimum is at most the distance at any recorded control instant
    # (recomputed here in each box's yawed frame), and it stays clear.
    (pair,) = rollout.pairs.values()
    dyn = make_dynamics(result.scenario.model)
    sizes = {a.id: np.asarray(a.shape_size) for a in result.scenario.agents}
    at_instants = np.inf
    for me, other in (("a1", "a2"), ("a2", "a1")):
        x_me, x_other = rollout.state_array(me), rollout.state_array(other)
        yaw = np.array([dyn.yaw(x) for x in x_other])
        rel = x_me[:, :3] - x_other[:, :3]
        local = np.column_stack(
            [
                np.cos(yaw) * rel[:, 0] + np.sin(yaw) * rel[:, 1],
                -np.sin(yaw) * rel[:, 0] + np.cos(yaw) * rel[:, 1],
                rel[:, 2],
            ]
        )
        excess = np.maximum(np.abs(local) - sizes[other] / 2, 0.0)
        at_instants = min(at_instants, np.linalg.norm(excess, axis=1).min())
    assert 0.0 < rollout.min_pairwise_distance() <= at_instants + 1e-12
    centres = rollout.state_array("a1")[:, :3] - rollout.state_array("a2")[:, :3]
    assert pair.center_distance <= np.linalg.norm(centres, axis=1).min() + 1e-12
    assert pair.collision_time is None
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


def test_deterministic_baseline_collides_on_the_double_integrator_crossing():
    """docs/results.md, Experiment 4: without noise, deterministic distributed MPC (the NLP) on
    the double-integrator crossing keeps exactly d_min from the other's previous plan, runs out
    of feasible plans near the encounter, and the robots collide (DR-CVaR does not, above)."""
    scenario = load_scenario(CROSSING, {**IPOPT, "risk.mode": "deterministic"})
    assert scenario.risk.n_samples == 5
    result = run_scenario(scenario)
    rollout = result.rollout
    assert result.controllers["a1"].constraint.name == "deterministic"
    assert rollout.exit_status is ExitStatus.COLLISION and rollout.min_pairwise_distance() == 0
    (pair,) = rollout.pairs.values()
    # The detector's first collision lies in the last control period, where the loop stopped.
    assert rollout.times[-2] < pair.collision_time <= rollout.times[-1]
    for steps in rollout.steps.values():
        assert all(s.theta == 0.0 for s in steps)  # no Wasserstein radius in this mode
        statuses = [s.result.status.value for s in steps]
        first_failure = next(k for k, v in enumerate(statuses) if v != "ok")
        assert set(statuses[:first_failure]) == {"ok"} and first_failure >= 10
        assert {s.result.solver_status for s in steps[first_failure:]} & {
            "Infeasible_Problem_Detected"
        }


def test_quadrotor_crossing_at_a_short_horizon_is_safe():
    scenario = load_scenario(CROSSING, {"mpc.horizon": 12, "risk.n_samples": 5})
    _assert_safe_crossing(run_scenario(scenario))


@pytest.fixture(scope="module")
def pruned_run(tmp_path_factory):
    # Pruned, the robots see each other late and end up braking face to face (the checked
    # fallback), so the run is cut at 5 s: enough for steps with and without the neighbour.
    return _saved_run(tmp_path_factory, {**IPOPT, "mpc.prune_neighbours": True, "sim.t_final": 5.0})


@pytest.mark.parametrize("run", ["distributed_run", "decentralized_run", "ipopt_run", "pruned_run"])
def test_every_solved_plan_in_the_audit_record_meets_the_worst_case_cvar_bound(run, request):
    """Both solver paths and settings; with pruning, a pruned neighbour was only checked, and
    on the halfspace path a far neighbour (no rows) only by its closed-form bound: every
    certified plan meets the bound against it all the same."""
    scenario, _, out = request.getfixturevalue(run)
    checked = 0
    pruned = [~load_audit(out, agent)["active"][:, 0] for agent in ("a1", "a2")]
    halfspace = str(load_audit(out, "a1")["solver_path"]) == "halfspace"
    if scenario.mpc.prune_neighbours or halfspace:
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


def test_cli_run_without_audit_writes_no_audit_and_replay_says_why(tmp_path):
    out = tmp_path / "run"
    (out).mkdir()
    (out / "audit_a9.npz").write_bytes(b"an earlier run's record")
    args = ["run", str(CROSSING), "--out", str(out), "--no-progress", "--no-audit"]
    args += ["--horizon", "10", "--samples", "3", "--set", "model.kind=double_integrator"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert list(out.glob("audit_*")) == []  # neither this run's nor the earlier one's
    assert (out / "trajectory.png").is_file() and not (out / "prediction_errors.png").exists()
    shown = CliRunner().invoke(app, ["replay", str(out), "--agent", "a1", "--step", "3"])
    assert shown.exit_code == 2 and "no audit record" in shown.output
    said = " ".join(shown.output.split())  # the console wraps long lines
    assert "--no-audit" in said and "records them again" in said


def test_cli_replay_prints_the_replayed_step_as_json(distributed_run):
    _, result, out = distributed_run
    k = next(k for k, s in enumerate(result.rollout.steps["a2"]) if s.result.status.value == "ok")
    shown = CliRunner().invoke(app, ["replay", str(out), "--agent", "a2", "--step", str(k)])
    assert shown.exit_code == 0, shown.output
    printed = json.loads(shown.output)
    direct = replay_step(out, "a2", k)
    assert (printed["agent_id"], printed["step"]) == ("a2", k)
    assert printed["recorded_status"] == printed["replayed_status"] == "ok"
    assert printed["max_solution_difference"] == direct.max_solution_difference
    assert printed["max_position_difference_m"] == direct.max_position_difference_m
    assert printed["max_solution_difference"] <= 1e-9


def test_cli_replay_of_an_unknown_agent_exits_2_naming_the_agents(distributed_run):
    out = distributed_run[2]
    shown = CliRunner().invoke(app, ["replay", str(out), "--agent", "zz", "--step", "0"])
    assert shown.exit_code == 2
    assert "error:" in shown.output and "a1" in shown.output and "Traceback" not in shown.output


def test_cli_plot_redraws_the_figures_from_the_run_files(distributed_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(distributed_run[2], run)
    assert not list(run.glob("*.png"))  # save_run writes data only
    shown = CliRunner().invoke(app, ["plot", str(run)])
    assert shown.exit_code == 0, shown.output
    listed = [line.removeprefix("figure: ") for line in shown.output.splitlines()]
    assert sorted(Path(p).name for p in listed) == ["prediction_errors.png", "trajectory.png"]
    for name in ("trajectory", "prediction_errors"):
        assert (run / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "<svg" in (run / f"{name}.svg").read_text()[:2000]
    # Drawn from steps.parquet: moved positions give a different trajectory figure.
    before = (run / "trajectory.png").read_bytes()
    table = pd.read_parquet(run / "steps.parquet")
    table.loc[table["agent"] == "a1", "py"] += 3.0
    table.to_parquet(run / "steps.parquet")
    assert CliRunner().invoke(app, ["plot", str(run)]).exit_code == 0
    assert (run / "trajectory.png").read_bytes() != before


def test_cli_plot_of_a_missing_folder_exits_2(tmp_path):
    shown = CliRunner().invoke(app, ["plot", str(tmp_path / "nothing")])
    assert shown.exit_code == 2
    assert "error:" in shown.output and "Traceback" not in shown.output


def test_fallback_counts_in_summary_and_steps_table_equal_the_branches_taken(tmp_path):
    """The deterministic baseline on the halfspace path, without reciprocal half-spaces, runs
    out of certified plans near the encounter (it keeps exactly d_min from the other's previous
    plan) and brakes."""
    scenario = load_scenario(
        CROSSING, {**FAST, "risk.mode": "deterministic", "mpc.reciprocal": False}
    )
    result = run_scenario(scenario)
    save_run(tmp_path, scenario, result.rollout, result.controllers, summarize(result.rollout))
    summary = json.loads((tmp_path / "summary.json").read_text())
    table = pd.read_parquet(tmp_path / "steps.parquet")
    taken = {a: [s.result.status.value for s in steps] for a, steps in result.rollout.steps.items()}
    assert any("fallback_brake" in kinds and "ok" in kinds for kinds in taken.values())
    for agent, kinds in taken.items():
        rows = table[(table["agent"] == agent) & (table["status"] != "final")]
        assert list(rows["status"]) == kinds
        assert list(rows["certified"]) == [k != "fallback_brake" for k in kinds]
        fallbacks = {k: kinds.count(k) for k in set(kinds) if k != "ok"}
        assert summary["agents"][agent]["fallbacks_by_kind"] == fallbacks
        assert summary["agents"][agent]["fallbacks"] == sum(fallbacks.values())
    assert summary["fallbacks"] == sum(len(k) - k.count("ok") for k in taken.values())
    assert summary["certified_share"] == pytest.approx(
        table["certified"].sum() / sum(map(len, taken.values()))
    )
    times = [s.result.solve_time_s for steps in result.rollout.steps.values() for s in steps]
    assert summary["over_period"] == sum(t > scenario.mpc.dt for t in times)
