"""`riskmpc experiment realtime`: its quick version end to end over Zenoh, and its table."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import require

require("zenoh")
require("msgspec")

from riskmpc.cli import app  # noqa: E402
from riskmpc.experiments.report import build_report  # noqa: E402
from riskmpc.experiments.sweep import RunSpec  # noqa: E402
from riskmpc.experiments.tables import realtime_table  # noqa: E402


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    root = tmp_path_factory.mktemp("realtime")
    result = CliRunner().invoke(app, ["experiment", "realtime", "--quick", "--out", str(root)])
    assert result.exit_code == 0, result.output
    return root / "realtime"


def test_quick_realtime_runs_each_repetition_over_zenoh_on_the_paced_clock(quick):
    meta = json.loads((quick / "experiment.json").read_text())
    assert meta["parameters"]["factors"] == [2.0] and meta["parameters"]["runs"] == 2
    rows = pd.read_parquet(quick / "results.parquet")
    assert list(rows["runtime"]) == ["zenoh", "zenoh"] and sorted(rows["seed"]) == [0, 1]
    assert rows["error"].isna().all() and (rows["sim.real_time_factor"] == 2.0).all()
    # Paced runs count their clock: every row has its misses, lag and latency.
    assert (rows["deadline_misses"] >= rows["deadline_misses_max"]).all()
    assert (rows["latency_p50_ms"] > 0).all() and (rows["world_max_lag_s"] >= 0).all()
    assert (quick / meta["figures"]["realtime"][0]).stat().st_size > 0


def test_the_realtime_table_is_its_rows(quick):
    rows = pd.read_parquet(quick / "results.parquet")
    (row,) = pd.read_csv(quick / "realtime.csv").to_dict("records")
    collided = rows["collision"].astype(bool)
    arrived = rows["goals_reached"] == rows["agents"]
    assert row["runs"] == 2 and row["collisions"] == int(collided.sum())
    assert row["success"] == int((arrived & ~collided).sum())
    assert row["min_robot_m"] == pytest.approx(rows["min_point_to_shape_m"].min())
    assert row["deadline_misses_per_agent_max"] == rows["deadline_misses_max"].max()
    assert row["below_floor"] == int((rows["min_altitude_plant_m"] < 0.3 - 0.01).sum())


def test_a_zenoh_spec_has_its_own_id_and_a_lockstep_one_keeps_the_old():
    lockstep = RunSpec.create("scenarios/formation6.yaml", {"sim.real_time_factor": 1.0}, 0)
    zenoh = RunSpec.create("scenarios/formation6.yaml", {"sim.real_time_factor": 1.0}, 0, "zenoh")
    assert lockstep.run_id != zenoh.run_id and zenoh.runtime == "zenoh"
    # The id of a lockstep spec is the one sweeps recorded before specs had a runtime.
    import hashlib

    key = '{"overrides":{"sim.real_time_factor":1.0},"scenario":"formation6","seed":0}'
    assert lockstep.run_id == hashlib.sha256(key.encode()).hexdigest()[:16]
    with pytest.raises(ValueError, match="runtime: must be one of"):
        RunSpec.create("scenarios/formation6.yaml", {}, 0, "ros")


def test_the_table_counts_collisions_floor_breaches_and_misses_per_factor():
    frame = pd.DataFrame(
        {
            "scenario": ["f"] * 3,
            "sim.real_time_factor": [1.0, 1.0, 0.5],
            "error": [None, None, None],
            "collision": [True, False, False],
            "goals_reached": [5, 6, 6],
            "agents": [6, 6, 6],
            "min_point_to_shape_m": [0.0, 0.2, 0.35],
            "min_altitude_plant_m": [0.25, 0.4, 0.295],
            "time_to_goal_s": [np.nan, 7.0, 8.0],
            "certified_share": [0.5, 0.9, 1.0],
            "deadline_misses": [30, 10, 0],
            "deadline_misses_max": [9, 4, 0],
            "world_max_lag_s": [0.1, 0.0, 0.0],
            "latency_p99_ms": [5.0, 3.0, 2.0],
            "solve_time_median_ms": [20.0, 10.0, 8.0],
        }
    )
    table = realtime_table(frame, floor_bound_m=0.3).set_index("rtf")
    assert table.loc[1.0, "collisions"] == 1 and table.loc[1.0, "success"] == 1
    assert table.loc[1.0, "below_floor"] == 1 and table.loc[0.5, "below_floor"] == 0
    assert table.loc[1.0, "deadline_misses_per_agent_max"] == 9
    assert table.loc[1.0, "deadline_misses_median"] == 20
    assert table.loc[1.0, "time_to_all_goals_s"] == 7.0
    assert table.loc[1.0, "certified_min_pct"] == pytest.approx(50.0)
    with pytest.raises(ValueError, match="missing columns"):
        realtime_table(frame.drop(columns="deadline_misses"), 0.3)


def test_report_shows_the_realtime_section(quick, tmp_path):
    written = build_report([quick], tmp_path)
    text = written["markdown"].read_text()
    assert "Repeated runs over Zenoh" in text
    assert re.search(r"rtf 2: \d of 2 runs reached every goal", text)


def test_realtime_refuses_parallel_workers_and_bad_factors(tmp_path):
    out = ["--out", str(tmp_path)]
    result = CliRunner().invoke(app, ["experiment", "realtime", "--quick", "--workers", "2", *out])
    assert result.exit_code == 2 and "one run at a time" in result.output
    result = CliRunner().invoke(app, ["experiment", "realtime", "--quick", "--rtfs", "0", *out])
    assert result.exit_code == 2 and "real-time factor must be in (0, 10]" in result.output
    result = CliRunner().invoke(app, ["experiment", "noise", "--quick", "--rtfs", "1", *out])
    assert result.exit_code == 2 and "--rtfs: only for realtime" in result.output
    assert not (tmp_path / "realtime").exists()
