"""The crossing in closed loop on the MuJoCo plant: the quadrotor MPC flies the hexacopters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from riskmpc.config import load_scenario
from riskmpc.runner import run_scenario
from riskmpc.sim.metrics import summarize
from riskmpc.types import ExitStatus

pytestmark = pytest.mark.mujoco

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


def test_short_crossing_holds_altitude_without_contact():
    scenario = load_scenario(
        CROSSING,
        {"sim.backend": "mujoco", "mpc.horizon": 8, "risk.n_samples": 5, "sim.t_final": 3.0},
    )
    result = run_scenario(scenario)
    summary = summarize(result.rollout)
    assert result.rollout.exit_status is ExitStatus.TIME_LIMIT
    contacts = summary["plant"]["contacts"]
    assert contacts["robot_robot_steps"] == 0 and contacts["robot_ground_steps"] == 0
    assert summary["plant"]["instability"] is None
    for agent, spec in zip(("a1", "a2"), scenario.agents, strict=True):
        x = result.rollout.state_array(agent)
        assert np.all(np.abs(x[:, 2] - spec.start[2]) < 0.3)  # start and goal are at z = 1 m
        # Each robot covers more than 4 of the 12 m towards its goal in 3 s.
        progress = np.abs(x[-1, 0] - spec.start[0])
        assert progress > 4.0
