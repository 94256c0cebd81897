"""The crossing in closed loop on the MuJoCo plant: the quadrotor MPC flies the hexacopters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from riskmpc.config import load_scenario
from riskmpc.records.metrics import summarize
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.types import ExitStatus

pytestmark = pytest.mark.mujoco

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


def test_short_crossing_holds_altitude_without_contact():
    scenario = load_scenario(
        CROSSING,
        {"sim.plant": "mujoco", "mpc.horizon": 8, "risk.n_samples": 5, "sim.t_final": 3.0},
    )
    result = run_scenario(scenario)
    summary = summarize(result.rollout)
    assert result.rollout.exit_status is ExitStatus.TIME_LIMIT
    contacts = summary["plant"]["contacts"]
    assert contacts["robot_robot_steps"] == 0 and contacts["robot_ground_steps"] == 0
    assert summary["plant"]["instability"] is None
    for agent, spec in zip(("a1", "a2"), scenario.agents, strict=True):
        x = result.rollout.state_array(agent)
        # Start and goal are at z = 1 m; the halfspace path trades up to ~0.9 m of climb for
        # forward acceleration (thrust is cheap in the stage cost, and at T = 8 every plan must
        # end hovering 0.8 s ahead), and never nears the floor.
        floor = scenario.world.floor_z + scenario.world.floor_clearance
        assert np.all(x[:, 2] > floor + 0.3) and np.all(x[:, 2] - spec.start[2] < 1.0)
        # Each robot covers more than 4 of the 12 m towards its goal in 3 s.
        progress = np.abs(x[-1, 0] - spec.start[0])
        assert progress > 4.0
