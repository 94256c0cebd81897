"""The memory estimate of a run, and `riskmpc run` refusing one that does not fit."""

from __future__ import annotations

import os

import numpy as np
from typer.testing import CliRunner

from riskmpc import memory
from riskmpc.cli import app
from riskmpc.config import load_scenario
from riskmpc.records.run_dir import audit_arrays
from riskmpc.runtime.lockstep import run_scenario

CROSSING = "scenarios/crossing.yaml"


def test_the_estimate_covers_what_a_run_records_and_grows_with_its_size():
    """A run to its time limit records no more than the estimate counts beyond the process's
    base (the audit arrays, counted by the record itself); and more agents' periods, samples
    or time cost more."""
    scenario = load_scenario(CROSSING, {"sim.t_final": 1.5, "model.kind": "double_integrator"})
    result = run_scenario(scenario)
    assert result.rollout.exit_status.value == "time_limit"
    recorded = sum(
        sum(np.asarray(v).nbytes for v in audit_arrays(a, result.rollout, c).values())
        for a, c in result.controllers.items()
    )
    counted = memory.estimate_run_bytes(scenario) - memory._BASE_BYTES
    assert recorded <= counted <= 20 * recorded
    base = memory.estimate_run_bytes(scenario)
    for change in ({"sim.t_final": 3.0}, {"risk.n_samples": 30}, {"mpc.horizon": 40}):
        assert memory.estimate_run_bytes(load_scenario(CROSSING, change)) > base
    assert memory.estimate_run_bytes(scenario, audit=False) < base
    assert memory.estimate_run_bytes(scenario, processes=3) > base


def test_the_available_memory_is_at_most_the_machine_s():
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert 0 < memory.available_bytes() <= total


def test_run_refuses_a_scenario_that_does_not_fit_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 2**20)
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", CROSSING, "--out", str(out), "--no-progress"])
    assert result.exit_code == 2
    assert "memory:" in result.output and "GiB are available" in result.output
    assert "--no-audit" in result.output and not out.exists()
    result = CliRunner().invoke(app, ["run", CROSSING, "--no-audit", "--out", str(out)])
    assert result.exit_code == 2 and "--no-audit" not in result.output.split("use")[-1]
