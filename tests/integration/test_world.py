"""The world in the controller: the floor bound and static obstacles, in closed loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from riskmpc.config import load_scenario, scenario_from_dict
from riskmpc.geometry import box_point_distance
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.types import ExitStatus

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = {"model.kind": "double_integrator", "mpc.horizon": 10, "risk.n_samples": 5}


def test_robots_whose_goals_lie_below_the_floor_stop_at_the_clearance():
    scenario = load_scenario(CROSSING, {**FAST, "sim.t_final": 8.0})
    data = scenario.model_dump(mode="json")
    for agent in data["agents"]:
        agent["goal"][2] = 0.0  # 0.3 m below the floor bound z_floor + clearance
    result = run_scenario(scenario_from_dict(data))
    lowest = min(np.min(result.rollout.state_array(a)[:, 2]) for a in ("a1", "a2"))
    assert result.rollout.exit_status is ExitStatus.TIME_LIMIT  # the goals are out of reach
    assert not result.rollout.collided
    floor = scenario.world.floor_z + scenario.world.floor_clearance
    # Down to the QP's floor (the bound plus a 0.1 m margin for the rollout), not through it.
    assert floor + 0.09 <= lowest <= floor + 0.12
    ends = [result.rollout.state_array(a)[-1, :2] for a in ("a1", "a2")]
    np.testing.assert_allclose(ends, [[6.0, -0.2], [-6.0, 0.2]], atol=0.3)


def test_a_static_obstacle_on_the_path_is_avoided_with_the_margin():
    data = load_scenario(CROSSING, FAST).model_dump(mode="json")
    data["agents"] = [{"id": "a1", "start": [-4.0, 0.0, 1.0], "goal": [4.0, 0.0, 1.0]}]
    data["world"]["obstacles"] = [{"center": [0.0, 0.1, 1.0], "size": [1.0, 1.0, 4.0], "yaw": 0.3}]
    scenario = scenario_from_dict(data)
    result = run_scenario(scenario)
    assert result.rollout.exit_status is ExitStatus.GOAL_REACHED
    x = result.rollout.state_array("a1")
    rotation = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    gaps = box_point_distance(x[:, :3], (1.0, 1.0, 4.0), (0.0, 0.1, 1.0), rotation)
    assert gaps.min() >= scenario.risk.d_min - 0.01  # the deterministic constraint's margin
    assert abs(x[:, 1]).max() > 0.5  # it went round, not through
    (reported,) = result.rollout.plant_report["obstacles"].values()
    assert reported["min_point_to_shape_m"] <= gaps.min() + 1e-9
