"""Sweeps: grid expansion, one row per run, resume, crashed runs, SIGKILL safety, Local vs Ray."""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from conftest import far_crossing, orphans_after_killing, require
from riskmpc.config import load_scenario
from riskmpc.experiments import (
    LocalPool,
    RayPool,
    RunSpec,
    execute,
    expand_grid,
    read_results,
    run_sweep,
)
from riskmpc.experiments import sweep as sweep_module
from riskmpc.experiments.store import parts_dir
from riskmpc.records.metrics import summarize
from riskmpc.runtime.lockstep import run_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
# About a second a run; the robots meet within it, so the observation noise makes the seed
# matter.
FAST = {
    "model.kind": "double_integrator",
    "mpc.horizon": 8,
    "risk.n_samples": 3,
    "sim.t_final": 3.5,
    "noise.observation_std": 0.05,
    # Identical results from different processes: no wall-clock cut of a period.
    "mpc.time_budget_s": 10.0,
}
GRID = {"risk.alpha": [0.05, 0.1]}
TIMINGS = [
    "wall_time_s",
    "solve_time_mean_ms",
    "solve_time_median_ms",
    "solve_time_p95_ms",
    "solve_time_p99_ms",
    "solve_time_max_ms",
    "budget_overrun_max_ms",
    "qp_time_max_ms",
]

_KILLABLE_SWEEP = """
import json, sys
from riskmpc.experiments import LocalPool, expand_grid, run_sweep

if __name__ == "__main__":
    cfg = json.loads(sys.argv[1])
    specs = expand_grid(cfg["scenario"], cfg["grid"], cfg["seeds"], cfg["base"])
    run_sweep(specs, cfg["out"], LocalPool(workers=1), progress=False)
"""


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    results = tmp_path_factory.mktemp("local") / "results.parquet"
    specs = expand_grid(CROSSING, GRID, 2, FAST)
    frame = run_sweep(specs, results, LocalPool(workers=2), progress=False)
    return specs, results, frame


@pytest.fixture(scope="module")
def ray_pool():
    ray = require("ray")
    yield RayPool(num_cpus=2)
    ray.shutdown()


def _snapshot(results: Path) -> dict[str, tuple[int, bytes]]:
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in parts_dir(results).iterdir()}


def test_expand_grid_is_the_product_times_seeds_with_stable_unique_ids():
    grid = {"risk.alpha": [0.05, 0.1], "risk.theta": [0.001, 0.01, 0.1]}
    specs = expand_grid(CROSSING, grid, 2, FAST)
    ids = {(s.overrides["risk.alpha"], s.overrides["risk.theta"], s.seed): s.run_id for s in specs}
    assert set(ids) == set(itertools.product([0.05, 0.1], [0.001, 0.01, 0.1], [0, 1]))
    assert len(specs) == 12 and len(set(ids.values())) == 12
    assert all(s.overrides.items() >= FAST.items() for s in specs)
    # The id depends on what is run, not on the order the settings were written in.
    swapped = expand_grid(CROSSING, dict(reversed(grid.items())), 2, dict(reversed(FAST.items())))
    assert {s.run_id for s in swapped} == set(ids.values())
    # The same run expanded from another grid keeps its id; a new run gets a new one.
    other = expand_grid(CROSSING, {"risk.alpha": [0.05, 0.2], "risk.theta": [0.001]}, [1], FAST)
    assert other[0].run_id == ids[(0.05, 0.001, 1)]
    assert other[1].run_id not in ids.values()
    assert [s.seed for s in expand_grid(CROSSING, GRID, [7, 3], FAST)] == [7, 3, 7, 3]


@pytest.mark.parametrize(
    ("grid", "match"),
    [({"risk.alpha": [0.1, 2]}, r"risk\.alpha.*2"), ({"risk.alfa": [0.1]}, r"risk\.alfa")],
)
def test_expand_grid_rejects_an_invalid_scenario_naming_the_setting(grid, match):
    with pytest.raises(ValueError, match=match):
        expand_grid(CROSSING, grid, 2, FAST)


@pytest.mark.parametrize(
    ("grid", "seeds", "base", "match"),
    [
        (GRID, 0, {}, "seeds"),
        (GRID, [], {}, "seeds"),
        (GRID, [1, 1], {}, "seeds"),
        (GRID, [-1], {}, "seeds"),
        ({"seed": [1, 2]}, 1, {}, "seed"),
        ({"risk.alpha": []}, 1, {}, r"risk\.alpha"),
        ({"risk.alpha": 0.1}, 1, {}, r"risk\.alpha"),
        ({"risk.alpha": [0.1, 0.1]}, 1, {}, "twice"),
        (GRID, 1, {"risk.alpha": 0.2}, "base_overrides"),
    ],
)
def test_expand_grid_rejects_malformed_arguments(grid, seeds, base, match):
    with pytest.raises(ValueError, match=match):
        expand_grid(CROSSING, grid, seeds, base)


def test_sweep_writes_one_row_per_spec(local_sweep):
    specs, results, frame = local_sweep
    assert list(frame["run_id"]) == [s.run_id for s in specs]
    assert list(frame["seed"]) == [s.seed for s in specs]
    assert list(frame["risk.alpha"]) == [s.overrides["risk.alpha"] for s in specs]
    assert frame["error"].isna().all() and not frame["collision"].any()
    assert sorted(p.name for p in parts_dir(results).iterdir()) == sorted(
        f"{s.run_id}.parquet" for s in specs
    )
    by_id = frame.sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(read_results(results), by_id)
    pd.testing.assert_frame_equal(pd.read_parquet(results), by_id)


def test_rerunning_a_finished_sweep_runs_nothing(local_sweep):
    specs, results, frame = local_sweep
    before = _snapshot(results)
    submitted = []

    class Recording:
        def map_unordered(self, specs):
            submitted.extend(specs)
            yield from LocalPool(workers=1).map_unordered(specs)

    again = run_sweep(specs, results, Recording(), progress=False)
    assert submitted == []
    assert _snapshot(results) == before
    pd.testing.assert_frame_equal(again, frame)


def test_a_row_matches_the_run_summary_and_the_seed_alone_changes_it(local_sweep):
    specs, _, frame = local_sweep
    spec = specs[1]
    scenario = load_scenario(CROSSING, {**spec.overrides, "seed": spec.seed})
    summary = summarize(run_scenario(scenario).rollout)
    row = frame.set_index("run_id").loc[spec.run_id]
    # Same spec in a worker process and here: identical results, not merely close ones.
    assert row["min_center_distance_m"] == summary["min_center_distance_m"]
    assert row["min_point_to_shape_m"] == summary["min_point_to_shape_m"]
    assert row["min_altitude_m"] == summary["min_altitude_m"]
    assert row["floor_contact_steps"] is None  # the numerical plant has no contacts
    assert (row["collision"], row["exit_status"]) == (summary["collision"], "time_limit")
    assert (row["fallbacks"], row["duration_s"]) == (summary["fallbacks"], summary["duration_s"])
    assert math.isnan(row["time_to_goal_s"])  # 3.5 s is too short to cross 12 m
    other_seed = frame.set_index("run_id").loc[specs[0].run_id]
    assert other_seed["min_center_distance_m"] != row["min_center_distance_m"]


def _fake_summary(arrivals):
    return {
        "exit_status": "goal_reached",
        "collision": np.bool_(False),
        "min_center_distance_m": np.float64(1.5),
        "min_point_to_shape_m": 0.25,
        "min_altitude_m": 0.9,
        "fallbacks": 3,
        "duration_s": 9.0,
        "plant": {"contacts": {"robot_robot_steps": 0, "robot_ground_steps": 12}},
        "solve_time": {"median_ms": 2.0, "p95_ms": 7.0, "mean_ms": 3.0, "std_ms": 1, "max_ms": 9},
        "agents": {f"a{n}": {"time_to_goal_s": t} for n, t in enumerate(arrivals)},
    }


@pytest.mark.parametrize(("arrivals", "expected"), [((4.0, 6.5), 6.5), ((4.0, None), math.nan)])
def test_row_metrics_are_taken_from_the_summary(monkeypatch, arrivals, expected):
    fake = lambda s, runtime: SimpleNamespace(rollout=None)  # noqa: E731
    monkeypatch.setattr(sweep_module.pipeline, "run", fake)
    monkeypatch.setattr(sweep_module, "summarize", lambda rollout: _fake_summary(arrivals))
    row = execute(RunSpec.create(CROSSING, {**FAST, "risk.alpha": 0.2}, 5))
    expected_row = {
        "scenario": "crossing",
        "seed": 5,
        "risk.alpha": 0.2,
        "exit_status": "goal_reached",
        "collision": False,
        "min_center_distance_m": 1.5,
        "min_point_to_shape_m": 0.25,
        "min_altitude_m": 0.9,
        "robot_contact_steps": 0,
        "floor_contact_steps": 12,
        "fallbacks": 3,
        "duration_s": 9.0,
        "solve_time_mean_ms": 3.0,
        "solve_time_median_ms": 2.0,
        "solve_time_p95_ms": 7.0,
        "error": None,
    }
    assert {k: row[k] for k in expected_row} == expected_row
    np.testing.assert_allclose(row["time_to_goal_s"], expected)
    assert type(row["collision"]) is bool and type(row["min_center_distance_m"]) is float


def test_an_exception_in_a_run_becomes_its_error(monkeypatch):
    def boom(scenario, runtime):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(sweep_module.pipeline, "run", boom)
    row = execute(RunSpec.create(CROSSING, FAST, 0))
    assert row["error"] == "RuntimeError: solver exploded"
    assert row["collision"] is None and math.isnan(row["min_center_distance_m"])


def test_a_crashing_run_is_a_row_and_the_others_complete(tmp_path):
    good, gone = tmp_path / "good.yaml", tmp_path / "gone.yaml"
    shutil.copy(CROSSING, good)
    shutil.copy(CROSSING, gone)
    specs = expand_grid(good, {}, 2, FAST) + expand_grid(gone, {}, 1, FAST)
    gone.unlink()
    frame = run_sweep(specs, tmp_path / "results.parquet", LocalPool(workers=2), progress=False)
    assert list(frame["run_id"]) == [s.run_id for s in specs]
    crashed = frame.iloc[2]
    assert crashed["error"].startswith("ScenarioError:") and "cannot read" in crashed["error"]
    assert math.isnan(crashed["min_center_distance_m"])
    assert frame.iloc[:2]["error"].isna().all()
    assert np.isfinite(frame.iloc[:2]["min_center_distance_m"].to_numpy(float)).all()


def test_a_sweep_killed_mid_run_resumes_without_loss_or_rerun(tmp_path):
    results = tmp_path / "results.parquet"
    grid = {"risk.alpha": [0.05, 0.1, 0.2]}
    cfg = {"scenario": str(CROSSING), "grid": grid, "seeds": 2, "base": FAST, "out": str(results)}
    script = tmp_path / "killable_sweep.py"
    script.write_text(_KILLABLE_SWEEP)
    log = (tmp_path / "stderr.txt").open("w")
    proc = subprocess.Popen(
        [sys.executable, str(script), json.dumps(cfg)],
        stdout=subprocess.DEVNULL,
        stderr=log,
        start_new_session=True,  # its own process group: the kill takes the workers too
    )
    try:
        deadline = time.monotonic() + 60
        while not (parts_dir(results).is_dir() and any(parts_dir(results).glob("*.parquet"))):
            assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()
            assert time.monotonic() < deadline, "no run finished within 60 s"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        log.close()
    before = {n: v for n, v in _snapshot(results).items() if n.endswith(".parquet")}
    assert 1 <= len(before) < 6 and not results.exists()

    specs = expand_grid(CROSSING, grid, 2, FAST)
    frame = run_sweep(specs, results, LocalPool(workers=2), progress=False)
    assert sorted(frame["run_id"]) == sorted(s.run_id for s in specs)
    assert frame["error"].isna().all()
    after = _snapshot(results)
    assert sorted(n for n in after if n.endswith(".parquet")) == sorted(
        f"{s.run_id}.parquet" for s in specs
    )
    assert {n: after[n] for n in before} == before
    assert len(read_results(results)) == 6


def test_the_workers_die_with_a_launcher_killed_alone(tmp_path):
    """SIGKILL of the launcher only (not its process group), while both workers are inside a
    long run (the crossing with goals 300 m apart, 600 s simulated: far longer than the test
    waits): they exit within seconds instead of running on as orphans."""
    far = far_crossing(tmp_path, 150.0)  # goals 300 m apart: no run ends before its time limit
    slow = {"model.kind": "double_integrator", "sim.t_final": 600.0}
    cfg = {
        "scenario": str(far),
        "grid": {"risk.alpha": [0.05, 0.1]},
        "seeds": 1,
        "base": slow,
        "out": str(tmp_path / "results.parquet"),
    }
    script = tmp_path / "killable_sweep.py"
    script.write_text(_KILLABLE_SWEEP.replace("workers=1", "workers=2"))
    proc = subprocess.Popen(
        [sys.executable, str(script), json.dumps(cfg)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        alive = orphans_after_killing(proc, children=2, cpu_s=2.0)  # both workers in a run
        assert not alive, f"orphans still running: {[w.pid for w in alive]}"
        assert not (tmp_path / "results.parquet").exists()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


def test_ray_gives_the_same_table_as_local(local_sweep, ray_pool, tmp_path):
    specs, _, local = local_sweep
    remote = run_sweep(specs, tmp_path / "results.parquet", ray_pool, progress=False)
    pd.testing.assert_frame_equal(remote.drop(columns=TIMINGS), local.drop(columns=TIMINGS))


def test_ray_pool_without_ray_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r"riskmpc\[ray\]"):
        list(RayPool().map_unordered([RunSpec.create(CROSSING, FAST, 0)]))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: LocalPool(workers=0), "workers"),
        (lambda: RayPool(num_cpus=0), "num_cpus"),
        (lambda: RayPool(address="auto", num_cpus=2), "num_cpus"),
    ],
)
def test_pools_reject_bad_settings(make, match):
    with pytest.raises(ValueError, match=match):
        make()
