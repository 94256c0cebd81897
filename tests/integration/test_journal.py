"""The run journal: periods on disk as a run goes, and `riskmpc recover` after a SIGKILL."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import far_crossing, wait_for_journal_segments
from riskmpc.cli import app
from riskmpc.config import load_scenario
from riskmpc.records.journal import JOURNAL_DIR, Journal, recover
from riskmpc.records.metrics import summarize
from riskmpc.records.run_dir import save_run, versions
from riskmpc.runner import make_dynamics
from riskmpc.runtime.lockstep import run_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
# The double-integrator crossing, with a budget no period reaches: runs repeat bit for bit.
DETERMINISTIC = {"model.kind": "double_integrator", "mpc.time_budget_s": 10.0}
ROW = ["agent", "step", "time_s", "px", "py", "pz", "status", "certified", "solver_status"]


def _journalled_run(out: Path, overrides: dict) -> tuple:
    scenario = load_scenario(CROSSING, overrides)
    journal = Journal(out, scenario, "test", make_dynamics(scenario.model), versions(), 0.0)
    result = run_scenario(scenario, on_period=journal.period)
    journal.flush()
    return scenario, result


def test_the_journal_holds_the_rows_of_steps_parquet_and_recover_rebuilds_them(tmp_path):
    """Every period goes to the journal as the row steps.parquet gets for it; `recover` makes
    steps.parquet of them and a summary whose numbers agree with the full run's metrics."""
    out = tmp_path / "run"
    scenario, result = _journalled_run(out, DETERMINISTIC)
    segments = sorted((out / JOURNAL_DIR).glob("steps-*.parquet"))
    assert len(segments) == len(result.rollout.times) - 1  # flush_s 0: one per period
    save_run(tmp_path / "full", scenario, result.rollout, result.controllers, {}, audit=False)
    full = pd.read_parquet(tmp_path / "full" / "steps.parquet")
    summary = recover(out)
    assert not (out / JOURNAL_DIR).exists()
    rows = pd.read_parquet(out / "steps.parquet")
    stepped = full[full["status"] != "final"].reset_index(drop=True)
    pd.testing.assert_frame_equal(rows.reset_index(drop=True), stepped, check_like=True)
    assert json.loads((out / "summary.json").read_text()) == summary
    metrics = summarize(result.rollout)
    assert summary["exit_status"] == "killed" and summary["collision"] is None
    assert summary["duration_s"] == pytest.approx(result.rollout.times[-2])
    # Centre distances at the control instants, by brute force over the rollout's states.
    states = {a: np.asarray(x)[:-1, :3] for a, x in result.rollout.states.items()}
    centres = np.linalg.norm(states["a1"] - states["a2"], axis=1).min()
    assert summary["min_center_distance_m"] == pytest.approx(centres)
    assert summary["min_center_distance_m"] >= metrics["min_center_distance_m"] - 1e-12
    dt = scenario.mpc.dt
    for agent_id, a in summary["agents"].items():
        reached = metrics["agents"][agent_id]["time_to_goal_s"]
        # At the first control instant within the tolerance: after the 1 ms plant check
        # (by less than a period), or never if the run's last instant came first.
        if a["time_to_goal_s"] is not None:
            assert 0.0 <= a["time_to_goal_s"] - reached < dt + 1e-9
        assert a["steps"] == len(result.rollout.steps[agent_id])
        certified = sum(s.result.certified for s in result.rollout.steps[agent_id])
        assert a["certified"] == certified


def test_a_journal_starts_with_its_first_segment_and_recover_needs_one(tmp_path):
    """Nothing is written before a run's first segment (a run refused at its start leaves no
    folder behind), and `recover` says that there is nothing to recover."""
    scenario = load_scenario(CROSSING, DETERMINISTIC)
    out = tmp_path / "run"
    journal = Journal(out, scenario, "test", make_dynamics(scenario.model), versions())
    journal.flush()
    assert not out.exists()
    done = CliRunner().invoke(app, ["recover", str(out)])
    assert done.exit_code == 2 and "no journal" in " ".join(done.output.split())


def test_a_lockstep_run_killed_by_sigkill_is_recovered_up_to_its_last_segment(tmp_path):
    """SIGKILL mid-run leaves the journal; `riskmpc recover` writes the run up to its last
    segment, row for row what an uninterrupted run of the same scenario records."""
    far = far_crossing(tmp_path, 1500.0)  # goals 3 km apart: more than a minute of wall time
    out = tmp_path / "run"
    command = [sys.executable, "-m", "riskmpc.cli", "run", str(far), "--out", str(out)]
    command += ["--no-progress", "--set", "sim.t_final=1200"]
    for key, value in DETERMINISTIC.items():
        command += ["--set", f"{key}={value}"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_journal_segments(out / JOURNAL_DIR, 2, proc)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not (out / "summary.json").exists()
    done = CliRunner().invoke(app, ["recover", str(out)])
    assert done.exit_code == 0, done.output
    assert (out / "trajectory.png").is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == "killed"
    rows = pd.read_parquet(out / "steps.parquet")
    periods = rows.groupby("agent")["step"].max()
    assert periods.nunique() == 1 and periods.iloc[0] >= 2
    # The same periods, run whole here: the recovered rows are theirs.
    k = int(periods.iloc[0])
    overrides = {**DETERMINISTIC, "sim.t_final": (k + 1) * 0.1}
    scenario = load_scenario(far, overrides)
    result = run_scenario(scenario)
    save_run(tmp_path / "again", scenario, result.rollout, result.controllers, {}, audit=False)
    again = pd.read_parquet(tmp_path / "again" / "steps.parquet")
    again = again[again["step"] <= k].reset_index(drop=True)
    np.testing.assert_array_equal(rows[ROW[:6]].to_numpy(), again[ROW[:6]].to_numpy())
    assert list(rows["solver_status"]) == list(again["solver_status"])
