"""Replaying a run's commands: the numerical plant reproduces the run, MuJoCo departs a little."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from riskmpc.config import load_scenario
from riskmpc.experiments.mismatch import replay_commands
from riskmpc.records.metrics import summarize
from riskmpc.records.run_dir import save_run
from riskmpc.runtime.lockstep import run_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


@pytest.mark.mujoco
def test_replayed_commands_reproduce_the_numerical_run(tmp_path):
    scenario = load_scenario(CROSSING, {"mpc.horizon": 5, "risk.n_samples": 3, "sim.t_final": 0.3})
    result = run_scenario(scenario)
    save_run(tmp_path, scenario, result.rollout, result.controllers, summarize(result.rollout))
    tracks = replay_commands(tmp_path, 0.3)
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    for agent in ("a1", "a2"):
        recorded = steps[steps["agent"] == agent].sort_values("step")[["px", "py", "pz"]]
        np.testing.assert_allclose(tracks["numerical"][agent], recorded.to_numpy(), atol=1e-9)
        gap = np.linalg.norm(tracks["mujoco"][agent] - tracks["numerical"][agent], axis=1)
        assert 0.0 < gap[-1] < 0.1  # the hexacopter is not the MPC's model, but close to it
