"""`riskmpc experiment scaling`: its quick version end to end, and the table it aggregates."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.config import load_scenario
from riskmpc.experiments.report import build_report
from riskmpc.experiments.tables import scaling_table
from riskmpc.generators import circle_scenario, forest_scenario


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    root = tmp_path_factory.mktemp("scaling")
    args = ["experiment", "scaling", "--quick", "--out", str(root), "--workers", "2"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return root / "scaling"


def test_quick_scaling_runs_every_case_in_both_settings_and_keeps_its_scenarios(quick):
    meta = json.loads((quick / "experiment.json").read_text())
    assert meta["command"].startswith("riskmpc experiment scaling --quick --out ")
    table = pd.read_csv(quick / meta["tables"]["scaling"])
    cases = set(
        zip(table["kind"], table["agents"], table["pillars"], table["setting"], strict=True)
    )
    expected = {
        (kind, n, p, s)
        for kind, n, p in (("circle", 2, 0), ("circle", 4, 0), ("forest", 4, 4))
        for s in ("distributed", "decentralized")
    }
    assert cases == expected and (table["runs"] == 1).all()
    # The scenarios the runs read are the generators' own, written beside the results.
    written = {p.stem: yaml.safe_load(p.read_text()) for p in (quick / "scenarios").glob("*")}
    assert written == {
        "circle2-p0-s0": circle_scenario(2, radius=4.0),
        "circle4-p0-s0": circle_scenario(4, radius=4.0),
        "forest4-p4-s0": forest_scenario(4, 4, field_m=6.0),
    }
    for files in meta["figures"].values():
        assert (quick / files[0]).stat().st_size > 0


def test_quick_scaling_reaches_every_goal_without_collision_and_the_table_is_its_rows(quick):
    rows = pd.read_parquet(quick / "results.parquet")
    table = pd.read_csv(quick / "scaling.csv")
    assert rows["error"].isna().all() and not rows["collision"].any()
    assert (rows["goals_reached"] == rows["agents"]).all()
    assert (table["success"] == 1).all() and (table["goals_pct"] == 100.0).all()
    # A forest run's obstacle distance comes from its pillars; a circle has none.
    for _, row in rows.iterrows():
        scenario = load_scenario(quick / "scenarios" / f"{row['scenario']}.yaml")
        assert math.isnan(row["min_obstacle_distance_m"]) == (not scenario.world.obstacles)
        assert row["agents"] == len(scenario.agents)
    forest = table[table["kind"] == "forest"]
    assert (forest["min_obstacle_m"] > 0).all()


def test_report_shows_the_scaling_section_with_its_figures(quick, tmp_path):
    written = build_report([quick], tmp_path)
    text = written["markdown"].read_text()
    assert "Swarm scaling" in text and "6 of 6 runs reached every goal" in text
    for name in ("solve_time", "time_to_goals"):
        assert (tmp_path / "figures" / "scaling" / f"{name}.png").is_file()


def test_report_finds_experiments_at_any_depth_and_keeps_same_named_ones_apart(quick, tmp_path):
    import shutil

    shutil.copytree(quick, tmp_path / "data" / "scaling")
    shutil.copytree(quick, tmp_path / "data" / "physics" / "scaling")
    written = build_report([tmp_path / "data"], tmp_path / "report")
    text = written["markdown"].read_text()
    titles = [line for line in text.splitlines() if line.startswith("## ")]
    assert titles == [
        "## Swarm scaling: the antipodal circle and pillar forests",
        "## Swarm scaling: the antipodal circle and pillar forests [physics/scaling]",
    ]
    assert "](figures/physics/scaling/solve_time.png)" in text
    assert "](figures/scaling/solve_time.png)" in text
    html_text = written["html"].read_text()
    assert 'id="scaling"' in html_text and 'id="physics/scaling"' in html_text


def _row(**values):
    base = {
        "kind": "circle",
        "agents": 4,
        "pillars": 0,
        "prediction.setting": "distributed",
        "error": None,
        "collision": False,
        "goals_reached": 4,
        "min_point_to_shape_m": 0.5,
        "min_obstacle_distance_m": np.nan,
        "time_to_goal_s": 10.0,
        "path_ratio_mean": 1.1,
        "certified_share": 1.0,
        "braking_share": 0.0,
        "deadlocked_agents": 0,
        "solve_time_median_ms": 5.0,
        "solve_time_p99_ms": 20.0,
        "solve_time_max_ms": 30.0,
        "budget_overrun_max_ms": 0.0,
        "min_altitude_plant_m": 1.4,
        "max_tilt_rad": 0.1,
        "wall_time_s": 3.0,
    }
    return {**base, **values}


def test_scaling_table_counts_success_only_for_complete_safe_runs_and_takes_the_extremes():
    frame = pd.DataFrame(
        [
            _row(),
            _row(collision=True, min_point_to_shape_m=0.0, solve_time_median_ms=7.0),
            _row(goals_reached=3, time_to_goal_s=np.nan, deadlocked_agents=1, certified_share=0.9),
            _row(error="RuntimeError: x", goals_reached=0, solve_time_p99_ms=90.0),
            _row(agents=8, goals_reached=8, time_to_goal_s=20.0, min_point_to_shape_m=0.2),
        ]
    )
    table = scaling_table(frame)
    four, eight = table.iloc[0], table.iloc[1]
    assert list(table["agents"]) == [4, 8]
    assert (four["runs"], four["success"], four["collisions"], four["errors"]) == (4, 1, 1, 1)
    assert four["goals_pct"] == pytest.approx(100 * (4 + 4 + 3 + 0) / 16)
    # Mean time to all goals over the runs where every robot arrived (two of the four rows).
    assert four["time_to_all_goals_s"] == pytest.approx(10.0)
    assert four["min_robot_m"] == 0.0 and four["deadlocked"] == 1
    assert four["certified_min_pct"] == pytest.approx(90.0)
    assert four["solve_p50_ms"] == pytest.approx(5.0) and four["solve_p99_ms"] == 90.0
    assert (eight["success"], eight["min_robot_m"]) == (1, 0.2)


def test_scaling_options_are_checked_and_only_for_scaling(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["experiment", "noise", "--sizes", "4", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--sizes: only for scaling and baselines" in result.output
    result = runner.invoke(app, ["experiment", "scaling", "--sizes", "4,x", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--sizes" in result.output
    result = runner.invoke(
        app, ["experiment", "scaling", "--sizes", "80", "--pillars", "none", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2 and "--agents: must be in 2..64, got 80" in result.output
