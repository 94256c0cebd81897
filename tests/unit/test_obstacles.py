"""Static obstacles: validated in the scenario, measured by both plants' collision metric."""

from __future__ import annotations

import math

import numpy as np
import pytest

from riskmpc.config import ScenarioError, scenario_from_dict
from riskmpc.runner import make_dynamics, make_plant
from riskmpc.types import ExitStatus


def _scenario(obstacle, plant="numerical", start=(0.0, 0.0, 1.0)):
    return scenario_from_dict(
        {
            "model": {"kind": "double_integrator" if plant == "numerical" else "quadrotor"},
            "agents": [
                {
                    "id": "a1",
                    "start": list(start),
                    "goal": [-5.0, 0.0, 1.0],
                    "shape_size": [1, 1, 1],
                }
            ],
            "sim": {"plant": plant, "t_final": 5.0},
            "world": {"obstacles": [obstacle]},
        }
    )


def test_a_start_inside_an_obstacle_is_rejected():
    with pytest.raises(ScenarioError, match=r"start of 'a1'.*world.obstacles\[0\]"):
        _scenario({"center": [0.2, 0.0, 1.0], "size": [1.0, 1.0, 1.0]})
    with pytest.raises(ScenarioError, match="world.obstacles.0.size"):
        _scenario({"center": [3.0, 0.0, 1.0], "size": [1.0, -1.0, 1.0]})


def test_distance_to_a_turned_obstacle_is_to_its_corner():
    scenario = _scenario({"center": [2.0, 0.0, 1.0], "size": [1.0, 1.0, 1.0], "yaw": math.pi / 4})
    plant = make_plant(scenario, make_dynamics(scenario.model))
    plant.reset(seed=0)
    gap = plant.report()["obstacles"]["a1-obstacle0"]["min_point_to_shape_m"]
    np.testing.assert_allclose(gap, 2.0 - math.sqrt(2) / 2, rtol=1e-12)


def test_flying_into_an_obstacle_is_a_collision_at_the_right_time():
    scenario = _scenario({"center": [2.0, 0.0, 1.0], "size": [1.0, 1.0, 1.0]})
    plant = make_plant(scenario, make_dynamics(scenario.model))
    plant.reset(seed=0)
    push = np.array([2.0, 0.0, 0.0])  # 2 m/s^2 along x; the face is 1.5 m away
    status = ExitStatus.RUNNING
    while not status.is_terminal:
        _, status, _ = plant.step({"a1": push})
    assert status is ExitStatus.COLLISION
    hit = plant.report()["obstacles"]["a1-obstacle0"]
    assert hit["min_point_to_shape_m"] == 0.0
    assert abs(hit["collision_time_s"] - math.sqrt(2 * 1.5 / 2.0)) <= 1.5e-3


@pytest.mark.mujoco
def test_landing_on_an_obstacle_is_a_physics_contact():
    top = 0.5
    scenario = _scenario(
        {"center": [0.0, 0.0, top / 2], "size": [1.0, 1.0, top]}, "mujoco", (0.0, 0.0, 1.5)
    )
    plant = make_plant(scenario, make_dynamics(scenario.model))
    plant.reset(seed=0)
    plant.set_rotor_speeds(0.0)
    for _ in range(6):
        _, status, _ = plant.step({"a1": np.zeros(4)})
    contacts = plant.report()["contacts"]
    assert contacts["robot_obstacle_steps"] > 0 and contacts["robot_ground_steps"] == 0
    assert set(contacts["by_pair"]) == {"a1-obstacle0"}
    # The hub's underside, 0.03 m below the centre, meets the top after sqrt(2 h / g).
    expected = math.sqrt(2 * (1.5 - 0.03 - top) / 9.81)
    assert abs(contacts["first_robot_obstacle_s"] - expected) < 2e-3
    assert status is ExitStatus.RUNNING  # it rests on top: the centre stays outside the box
