"""`riskmpc experiment baselines`: its quick version end to end, and the table it aggregates."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import require
from riskmpc.cli import app
from riskmpc.experiments.baselines import METHODS
from riskmpc.experiments.report import build_report
from riskmpc.experiments.tables import baselines_table

require("pyrvo")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    root = tmp_path_factory.mktemp("baselines")
    args = ["experiment", "baselines", "--quick", "--out", str(root), "--workers", "2"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return root / "baselines"


def test_quick_baselines_run_every_method_on_every_case_at_every_noise_level(quick):
    meta = json.loads((quick / "experiment.json").read_text())
    table = pd.read_csv(quick / meta["tables"]["baselines"])
    cells = set(zip(table["case"], table["method"], table["sigma"], strict=True))
    assert cells == {
        (c, m, s) for c in ("crossing", "circle4") for m in METHODS for s in (0.0, 0.3)
    }
    assert (table["runs"] == 1).all() and (table["failed"] == 0).all()
    rows = pd.read_parquet(quick / "results.parquet")
    assert set(rows["risk.mode"]) == set(METHODS)
    np.testing.assert_array_equal(rows["noise.observation_std"], rows["noise.prediction_std"])
    assert (quick / meta["figures"]["frontier"][0]).stat().st_size > 0


def test_quick_baselines_fly_without_collision_and_the_table_is_its_rows(quick):
    rows = pd.read_parquet(quick / "results.parquet")
    table = pd.read_csv(quick / "baselines.csv")
    assert rows["error"].isna().all() and not rows["collision"].any()
    for _, row in table.iterrows():
        case = "crossing" if row["case"] == "crossing" else "circle4-s0"
        mine = rows[
            (rows["scenario"] == case)
            & (rows["risk.mode"] == row["method"])
            & (rows["noise.observation_std"] == row["sigma"])
        ]
        assert len(mine) == 1
        run = mine.iloc[0]
        assert row["min_point_to_shape_m"] == pytest.approx(run["min_point_to_shape_m"])
        assert row["certified_pct"] == pytest.approx(100 * run["certified_share"])
        arrived = run["goals_reached"] == run["agents"]
        assert row["success"] == int(arrived)
        if arrived:
            assert row["time_to_all_goals_s"] == pytest.approx(run["time_to_goal_s"])


def test_every_run_keeps_its_near_active_instances_and_the_table_counts_their_violations(quick):
    """The calibration of each method, recounted from the instances each run wrote."""
    rows = pd.read_parquet(quick / "results.parquet")
    table = pd.read_csv(quick / "baselines.csv").set_index(["case", "method", "sigma"])
    counted = {}
    for _, run in rows.iterrows():
        near = pd.read_parquet(quick / "instances" / f"{run['run_id']}.parquet")
        assert (near["slack_nominal"] < 0.5).all()  # near-active: within 0.5 m of binding
        assert run["near_active"] == len(near)
        assert run["violations"] == int((near["F_plan"] > 0).sum())
        case = "crossing" if run["scenario"] == "crossing" else "circle4"
        counted[case, run["risk.mode"], run["noise.observation_std"]] = near
    measured = set()
    for key, near in counted.items():
        row = table.loc[key]
        assert row["near_active"] == len(near)
        if len(near):
            measured.add(key[1])
            rate = 100.0 * (near["F_plan"] > 0).mean()
            assert row["violation_pct"] == pytest.approx(rate)
            assert row["violation_low_pct"] <= rate <= row["violation_high_pct"]
        else:
            assert np.isnan(row["violation_pct"])
    assert measured == set(METHODS)  # every method's plans came near enough to be measured
    # Per horizon step l, pooled over the cases: each (method, sigma) splits its instances.
    steps = pd.read_csv(quick / "baselines_by_step.csv")
    for (method, sigma), rows in steps.groupby(["method", "sigma"]):
        pooled = [near for (_, m, s), near in counted.items() if (m, s) == (method, sigma)]
        pooled = pd.concat(pooled)
        assert rows["n"].sum() == len(pooled)
        for _, r in rows.iterrows():
            at_l = pooled[pooled["l"] == r["l"]]
            assert r["n"] == len(at_l)
            assert r["rate"] == pytest.approx((at_l["F_plan"] > 0).mean())
    meta = json.loads((quick / "experiment.json").read_text())
    assert (quick / meta["figures"]["violations_by_step"][0]).stat().st_size > 0


def test_baselines_table_takes_the_median_time_over_complete_runs_and_the_extremes():
    base = {
        "case": "c",
        "risk.mode": "orca",
        "noise.observation_std": 0.1,
        "error": None,
        "exit_status": "goal_reached",
        "min_center_distance_m": 1.0,
        "fallbacks": 0,
        "path_ratio_mean": 1.1,
        "braking_share": 0.0,
        "agents": 4,
    }
    runs = [
        dict(collision=False, goals_reached=4, time_to_goal_s=10.0, min_point_to_shape_m=0.5,
             solve_time_median_ms=1.0, certified_share=1.0),
        dict(collision=True, goals_reached=4, time_to_goal_s=2.0, min_point_to_shape_m=0.0,
             solve_time_median_ms=3.0, certified_share=0.5),
        dict(collision=False, goals_reached=3, time_to_goal_s=None, min_point_to_shape_m=0.4,
             solve_time_median_ms=2.0, certified_share=0.9),
        dict(collision=False, goals_reached=4, time_to_goal_s=14.0, min_point_to_shape_m=0.6,
             solve_time_median_ms=9.0, certified_share=0.8),
    ]  # fmt: skip
    frame = pd.DataFrame([{**base, **r} for r in runs])
    row = baselines_table(frame).iloc[0]
    assert row["runs"] == 4 and row["collisions"] == 1 and row["success"] == 2
    assert row["time_to_all_goals_s"] == pytest.approx(10.0)  # median of 10, 2, 14
    assert row["min_point_to_shape_m"] == 0.0 and row["solve_p50_ms"] == pytest.approx(2.5)
    assert row["certified_pct"] == pytest.approx(80.0)
    assert row["collision_ci_low_pct"] < 25.0 < row["collision_ci_high_pct"]


def test_report_shows_the_baselines_section(quick, tmp_path):
    written = build_report([quick], tmp_path)
    text = written["markdown"].read_text()
    assert "chance-constrained MPC, ORCA" in text
    assert "orca: 0 of 4 runs with a collision" in text
    assert (tmp_path / "figures" / "baselines" / "frontier.png").is_file()


def test_baselines_options_are_checked(tmp_path):
    runner = CliRunner()
    done = runner.invoke(app, ["experiment", "baselines", "--quick", "--rtfs", "1"])
    assert done.exit_code == 2 and "only for realtime" in done.output
    done = runner.invoke(
        app, ["experiment", "baselines", "--quick", "--sigmas", "-1", "--out", str(tmp_path)]
    )
    assert done.exit_code == 2 and "sigmas" in done.output
