"""`riskmpc bench` and `riskmpc sweep` from the command line, on tiny problems."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from riskmpc.bench import bench_grid
from riskmpc.cli import app
from riskmpc.config import load_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
TINY = {"model.kind": "double_integrator", "sim.t_final": 2.0}


def test_bench_grid_reports_every_cell_and_path_from_one_run():
    pytest.importorskip("do_mpc")
    grid = bench_grid(load_scenario(CROSSING, TINY), [4], [2, 3], ["riskmpc", "paper-stack"])
    assert [(c["horizon"], c["n_samples"]) for c in grid["cells"]] == [(4, 2), (4, 3)]
    for cell in grid["cells"]:
        for name in ("riskmpc", "paper-stack"):
            stats = cell["paths"][name]
            assert stats["n_solves"] > 0
            assert 0.0 <= stats["success_share"] <= 1.0
            assert stats["p95_ms"] >= stats["median_ms"] > 0
        assert cell["speedup_vs"]["paper-stack"] == pytest.approx(
            cell["paths"]["paper-stack"]["median_ms"] / cell["paths"]["riskmpc"]["median_ms"]
        )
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
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    rows = data["neighbour_scaling"]["rows"]
    assert [(r["neighbours"], r["pruning"]) for r in rows] == [
        (1, False),
        (1, True),
        (6, False),
        (6, True),
    ]
    # Without pruning every neighbour is constrained; with it, the pair 9.5 m down the path
    # starts beyond the reach of the 2 s horizon.
    constrained = [r["mean_constrained"] for r in rows]
    assert constrained[:3] == [1.0, 1.0, 6.0] and 4.0 <= constrained[3] < 6.0
    assert data["grid"]["cells"][0]["horizon"] == 4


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
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0
    assert len(pd.read_parquet(tmp_path / "results.parquet")) == 2


def test_sweep_cli_rejects_a_bad_grid_value(tmp_path):
    result = CliRunner().invoke(
        app, ["sweep", str(CROSSING), "--grid", "risk.alpha=2", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert "risk.alpha" in result.output
