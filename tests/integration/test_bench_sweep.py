"""`riskmpc bench` and `riskmpc sweep` from the command line, on tiny problems."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import require
from riskmpc.bench import benchmarks as bench
from riskmpc.bench.benchmarks import bench_grid
from riskmpc.cli import app
from riskmpc.config import load_scenario
from riskmpc.experiments.store import parts_dir
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.types import SolveStatus

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
TINY = {"model.kind": "double_integrator", "sim.t_final": 2.0}


def test_bench_grid_hands_every_path_the_same_problems(monkeypatch):
    """The other paths re-solve exactly the first agent's closed-loop problems: same start
    states, same neighbour data, one solve per recorded step, in order; the digests agree."""
    require("do_mpc")
    from riskmpc.bench import paper_stack

    runs, handed = [], []
    original_step = paper_stack.PaperStackController.step

    def recording_step(self, problem):
        p = problem
        handed.append((np.array(p.x0), list(p.neighbours), p.theta, p.alpha, p.d_min))
        return original_step(self, problem)

    def recording_run(scenario):
        runs.append(run_scenario(scenario))
        return runs[-1]

    monkeypatch.setattr(paper_stack.PaperStackController, "step", recording_step)
    monkeypatch.setattr(bench, "run_scenario", recording_run)
    grid = bench_grid(load_scenario(CROSSING, TINY), [4], [2, 3], ["paper-stack", "ipopt"])
    assert [(c["horizon"], c["n_samples"]) for c in grid["cells"]] == [(4, 2), (4, 3)]
    assert len(runs) == 2
    digests = set()
    for cell, result in zip(grid["cells"], runs, strict=True):
        steps = result.rollout.steps
        problems, handed[:] = handed[: len(steps["a1"])], handed[len(steps["a1"]) :]
        ours = cell["paths"]["riskmpc"]
        # 2 s at 0.1 s for two agents; the other paths re-solve the first agent's 20 periods.
        assert ours["n_solves"] == sum(len(s) for s in steps.values()) == 40
        assert cell["solver_path"] == "halfspace"
        assert cell["certified_share"] == 1.0 and cell["collision"] is False
        assert ours["success_share"] == np.mean(
            [s.result.status is SolveStatus.OK for per in steps.values() for s in per]
        )
        states = result.rollout.state_array("a1")
        risk = result.scenario.risk
        for k, (step, (x0, neighbours, theta, alpha, d_min)) in enumerate(
            zip(steps["a1"], problems, strict=True)
        ):
            np.testing.assert_array_equal(x0, states[k])
            assert (theta, alpha, d_min) == (risk.theta, risk.alpha, risk.d_min)
            (forecast,) = neighbours
            (recorded,) = step.forecasts.values()
            for name in ("centers", "A", "b", "samples", "weights"):
                np.testing.assert_array_equal(getattr(forecast, name), getattr(recorded, name))
        for name in ("paper-stack", "ipopt"):
            stats = cell["paths"][name]
            assert stats["n_solves"] == len(steps["a1"]) == 20
            assert stats["problems_sha256"] == ours["problems_sha256"]
            assert stats["success_share"] == 1.0
            assert cell["speedup_vs"][name] == pytest.approx(
                stats["median_ms"] / ours["first_agent_median_ms"]
            )
        digests.add(ours["problems_sha256"])
    assert len(digests) == 2  # the two cells are different problems
    assert handed == []
    assert grid["versions"]["casadi"] != "not installed"


def test_bench_cli_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    scenario = tmp_path / "s.yaml"
    scenario.write_text(
        CROSSING.read_text()
        .replace("kind: quadrotor", "kind: double_integrator")
        .replace("t_final: 30.0", "t_final: 2.0")
    )
    result = CliRunner().invoke(
        app,
        [
            "bench",
            "--scenario",
            str(scenario),
            "--horizons",
            "4",
            "--samples",
            "2",
            "--neighbours",
            "1,6",
            "--vs-ipopt",
            "--run",
            str(scenario),
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    rows = data["neighbour_scaling"]["rows"]
    paths = ["halfspace", "ipopt", "ipopt-pruned"]
    assert [(r["neighbours"], r["path"]) for r in rows] == [(n, p) for n in (1, 6) for p in paths]
    # The halfspace path and unpruned IPOPT constrain every neighbour; with pruning, the pair
    # 9.5 m down the path starts beyond the reach of the 2 s horizon.
    constrained = [r["mean_constrained"] for r in rows]
    assert constrained[:5] == [1.0, 1.0, 1.0, 6.0, 6.0] and 4.0 <= constrained[5] < 6.0
    assert all(r["certified_share"] == 1.0 for r in rows if r["path"] == "halfspace")
    assert data["grid"]["cells"][0]["horizon"] == 4
    (run,) = data["runs"]
    assert run["n_solves"] == 40 and run["collision"] is False and run["solver_path"] == "halfspace"


def test_sweep_cli_runs_the_grid_and_resumes(tmp_path):
    args = [
        "sweep",
        str(CROSSING),
        "--grid",
        "risk.theta=1e-3,0.01",
        "--seeds",
        "1",
        "--set",
        "model.kind=double_integrator",
        "--set",
        "sim.t_final=1.0",
        "--set",
        "mpc.horizon=5",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
        "--no-progress",
    ]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    table = pd.read_parquet(tmp_path / "results.parquet")
    assert sorted(table["risk.theta"]) == [0.001, 0.01]
    assert table["error"].isna().all()
    parts = parts_dir(tmp_path / "results.parquet")
    before = {
        p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in parts.iterdir()
    }
    assert len(before) == 2
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    # A run that executed again would have replaced its part (atomically: a new inode).
    after = {
        p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in parts.iterdir()
    }
    assert after == before
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "results.parquet"), table)


def test_sweep_cli_rejects_a_bad_grid_value(tmp_path):
    result = CliRunner().invoke(
        app, ["sweep", str(CROSSING), "--grid", "risk.alpha=2", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert "risk.alpha" in result.output
