"""The run pipeline: the runtime seam refuses what a runtime cannot do, and `record` writes the
summary every caller reads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from riskmpc import pipeline
from riskmpc.config import load_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
QUICK = {"model.kind": "double_integrator", "mpc.horizon": 10, "risk.n_samples": 5}


def test_the_runtime_seam_refuses_unknown_runtimes_and_zenoh_options_on_lockstep():
    scenario = load_scenario(CROSSING, QUICK)
    with pytest.raises(ValueError, match="runtime: 'ros' is not one of"):
        pipeline.run(scenario, "ros")
    with pytest.raises(ValueError, match="only for the zenoh runtime"):
        pipeline.run(scenario, "lockstep", remote=["a2"])


def test_record_writes_the_run_with_its_command_wall_time_and_runtime(tmp_path):
    scenario = load_scenario(CROSSING, {**QUICK, "sim.t_final": 1.0})
    seen = []
    result = pipeline.run(scenario, on_period=lambda k, t, states, steps: seen.append(k))
    summary, paths = pipeline.record(tmp_path, scenario, result, "riskmpc run x", flight=False)
    assert seen == list(range(len(result.rollout.times) - 1))  # every period, in order
    written = json.loads(paths["summary"].read_text())
    assert written["command"] == "riskmpc run x" == summary["command"]
    assert written["runtime"] == {"runtime": "lockstep"}
    assert written["wall_time_s"] == pytest.approx(result.wall_time_s)
    assert "flight" not in paths and not (tmp_path / "flight.mcap").exists()
    assert sorted(p.name for p in tmp_path.glob("audit_*.npz")) == ["audit_a1.npz", "audit_a2.npz"]
