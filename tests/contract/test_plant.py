"""Every built-in plant satisfies the `Plant` seam: reset, step, metrics, repeatable by seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from riskmpc.config import load_scenario
from riskmpc.runner import make_dynamics, make_plant
from riskmpc.sim import NumericalSimulator, Plant
from riskmpc.types import ExitStatus

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


def _plants(kind: str):
    if kind == "numerical":
        scenario = load_scenario(CROSSING, {"model.kind": "double_integrator"})
        dyn = make_dynamics(scenario.model)
        yield NumericalSimulator(dyn, scenario.agents, scenario.sim, scenario.mpc.dt), scenario
    scenario = load_scenario(CROSSING, {"sim.plant": kind})
    yield make_plant(scenario, make_dynamics(scenario.model)), scenario


@pytest.mark.parametrize("kind", ["numerical", pytest.param("mujoco", marks=pytest.mark.mujoco)])
def test_builtin_plants_follow_the_contract(kind):
    for plant, scenario in _plants(kind):
        assert isinstance(plant, Plant)
        first = plant.reset(seed=0)
        assert set(first) == {a.id for a in scenario.agents}
        for spec in scenario.agents:
            np.testing.assert_allclose(first[spec.id][:3], spec.start)
            assert first[spec.id].shape == (plant.dynamics.n_x,)
        hover = {a: plant.dynamics.hover_input() for a in first}
        states, status, info = plant.step(hover)
        assert status is ExitStatus.RUNNING
        assert info.time == pytest.approx(plant.time) and plant.time == pytest.approx(
            scenario.mpc.dt
        )
        n_sub = round(scenario.mpc.dt / scenario.sim.plant_dt)
        assert all(t.shape == (n_sub + 1, plant.dynamics.n_x) for t in info.trajectories.values())
        assert set(plant.pairs) == {("a1", "a2")}
        assert all(plant.path_length[a] >= 0.0 for a in first)
        again = plant.reset(seed=0)
        assert plant.time == 0.0
        for a in first:
            np.testing.assert_array_equal(again[a], first[a])
        replayed = plant.step(hover)[0]
        for a in first:
            np.testing.assert_array_equal(replayed[a], states[a])
