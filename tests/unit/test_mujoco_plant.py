"""The MuJoCo plant: hover, free fall, yaw sign, contacts, instability and bad commands."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from riskmpc.config import scenario_from_dict
from riskmpc.runner import make_dynamics, make_plant
from riskmpc.sim.monitor import CommandError
from riskmpc.types import ExitStatus

pytestmark = pytest.mark.mujoco

G = 9.81
MASS = 1.5 + 6 * 0.005  # body + rotors [kg]
K_F = 8.54858e-6


def _plant(agents, **sim):
    scenario = scenario_from_dict(
        {
            "agents": agents,
            "mpc": {"dt": 0.1},
            "sim": {"plant": "mujoco", "t_final": 10.0, **sim},
        }
    )
    return make_plant(scenario, make_dynamics(scenario.model))


def _agent(name, start, size=(0.5, 0.5, 0.5), yaw=0.0):
    return {
        "id": name,
        "start": start,
        "goal": [9.0, 9.0, 9.0],
        "shape_size": size,
        "start_yaw": yaw,
    }


def _hover_command():
    return np.array([MASS * G, 0.0, 0.0, 0.0])


def test_hover_holds_position_for_one_second_at_the_hover_rotor_speed():
    plant = _plant([_agent("a1", [0.0, 0.0, 1.0], yaw=0.7)])
    start = plant.reset(seed=0)["a1"]
    for _ in range(10):
        states, status, _ = plant.step({"a1": _hover_command()})
        assert status is ExitStatus.RUNNING
    np.testing.assert_allclose(states["a1"], start, atol=1e-6)
    np.testing.assert_allclose(plant.rotor_speeds, math.sqrt(MASS * G / (6 * K_F)), rtol=1e-9)


def test_free_fall_with_rotors_off_follows_g():
    plant = _plant([_agent("a1", [0.0, 0.0, 5.0])])
    plant.reset(seed=0)
    plant.set_rotor_speeds(0.0)
    for k in range(1, 9):
        states, _, info = plant.step({"a1": np.zeros(4)})
        t = 0.1 * k
        np.testing.assert_allclose(states["a1"][2], 5.0 - G * t**2 / 2, atol=1e-6)
        np.testing.assert_allclose(states["a1"][5], -G * t, atol=1e-6)
    # The 1 ms samples of the step follow the parabola too.
    times = 0.7 + 1e-3 * np.arange(101)
    np.testing.assert_allclose(info.trajectories["a1"][:, 2], 5.0 - G * times**2 / 2, atol=1e-6)


def test_a_positive_yaw_moment_turns_the_body_counter_clockwise():
    plant = _plant([_agent("a1", [0.0, 0.0, 2.0])])
    plant.reset(seed=0)
    states, _, _ = plant.step({"a1": _hover_command() + [0.0, 0.0, 0.0, 0.05]})
    assert states["a1"][11] > 0.0 and states["a1"][8] > 0.0
    plant.reset(seed=0)
    states, _, _ = plant.step({"a1": _hover_command() - [0.0, 0.0, 0.0, 0.05]})
    assert states["a1"][11] < 0.0


def test_landing_on_the_floor_is_reported_as_a_contact():
    plant = _plant([_agent("a1", [0.0, 0.0, 1.0])])
    plant.reset(seed=0)
    plant.set_rotor_speeds(0.0)
    for _ in range(8):
        plant.step({"a1": np.zeros(4)})
    contacts = plant.report()["contacts"]
    assert contacts["robot_robot_steps"] == 0 and contacts["robot_ground_steps"] > 0
    # The hub's underside (0.03 m below the centre) reaches the floor after sqrt(2 h / g).
    expected = math.sqrt(2 * (1.0 - 0.03) / G)
    assert abs(contacts["first_robot_ground_s"] - expected) < 2e-3
    assert set(contacts["by_pair"]) == {"a1-floor"}


def test_a_robot_falling_on_another_is_a_robot_robot_contact():
    plant = _plant(
        [
            _agent("a1", [0.0, 0.0, 1.0], size=(0.1, 0.1, 0.1)),
            _agent("a2", [0.0, 0.0, 1.5], size=(0.1, 0.1, 0.1)),
        ]
    )
    plant.reset(seed=0)
    plant.set_rotor_speeds([[plant.hover_rotor_speed()] * 6, [0.0] * 6])
    for _ in range(5):
        plant.step({"a1": _hover_command(), "a2": np.zeros(4)})
    contacts = plant.report()["contacts"]
    assert contacts["robot_robot_steps"] > 0
    assert contacts["by_pair"].get("a1-a2", 0) > 0


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_command_raises_naming_the_agent(bad):
    plant = _plant([_agent("a1", [0.0, 0.0, 1.0]), _agent("a2", [3.0, 0.0, 1.0])])
    plant.reset(seed=0)
    with pytest.raises(CommandError, match="agent 'a2'"):
        plant.step({"a1": _hover_command(), "a2": np.array([bad, 0.0, 0.0, 0.0])})


def test_an_out_of_range_command_raises_naming_the_agent():
    plant = _plant([_agent("a1", [0.0, 0.0, 1.0])])
    plant.reset(seed=0)
    with pytest.raises(CommandError, match="agent 'a1'.*thrust"):
        plant.step({"a1": np.array([-5.0, 0.0, 0.0, 0.0])})


def test_a_bad_physics_state_ends_the_run_as_unstable(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the warning to MUJOCO_LOG.TXT in the cwd
    plant = _plant([_agent("a1", [0.0, 0.0, 1.0])])
    plant.reset(seed=0)
    before = plant.step({"a1": _hover_command()})[0]["a1"]
    plant.data.qvel[0] = np.nan  # MuJoCo would reset this silently and carry on
    states, status, info = plant.step({"a1": _hover_command()})
    assert status is ExitStatus.UNSTABLE
    assert "mjWARN_BADQVEL" in plant.report()["instability"]
    # The run stops at the first bad plant step: no sample of MuJoCo's silent reset comes back.
    assert info.trajectories["a1"].shape[0] == 1
    np.testing.assert_allclose(states["a1"][:3], before[:3])
    assert info.time == plant.time == pytest.approx(0.1)


def test_mujoco_needs_the_quadrotor_model():
    with pytest.raises(ValueError, match="model.kind 'quadrotor'"):
        scenario_from_dict(
            {
                "agents": [_agent("a1", [0.0, 0.0, 1.0])],
                "model": {"kind": "double_integrator"},
                "sim": {"plant": "mujoco"},
            }
        )


def test_the_rate_loop_makes_the_airframe_roll_as_the_model_predicts():
    """From hover, u2 = 0.1 N m held for 0.1 s: the model's roll rate is u2 t / I_xx."""
    expected = 0.1 * 0.1 / 0.0348  # FIREFLY's I_xx in the MPC model
    errors = {}
    for low_level in ("rate", "direct"):
        plant = _plant([_agent("a1", [0.0, 0.0, 2.0])], low_level=low_level)
        plant.reset(seed=0)
        states, _, _ = plant.step({"a1": _hover_command() + [0.0, 0.1, 0.0, 0.0]})
        errors[low_level] = abs(states["a1"][9] - expected)
    assert errors["rate"] < 0.02 * expected
    # Without the loop the motor lag delays the moment: the rate falls short.
    assert errors["direct"] > 5 * errors["rate"]


def test_without_mujoco_the_cli_says_which_extra_to_install(monkeypatch, tmp_path):
    import sys

    from typer.testing import CliRunner

    from riskmpc.cli import app

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    crossing = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
    result = CliRunner().invoke(
        app, ["run", str(crossing), "--set", "sim.plant=mujoco", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert "riskmpc[mujoco]" in result.output
