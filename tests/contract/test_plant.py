"""Every built-in plant satisfies the `Plant` seam: reset, step, metrics, repeatable by seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from riskmpc.config import load_scenario
from riskmpc.runner import make_dynamics
from riskmpc.sim import NumericalSimulator, Plant
from riskmpc.types import ExitStatus

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


def _plants():
    scenario = load_scenario(CROSSING, {"model.kind": "double_integrator"})
    dyn = make_dynamics(scenario.model)
    yield NumericalSimulator(dyn, scenario.agents, scenario.sim, scenario.mpc.dt), scenario


def test_builtin_plants_follow_the_contract():
    for plant, scenario in _plants():
        assert isinstance(plant, Plant)
        first = plant.reset(seed=0)
        assert set(first) == {a.id for a in scenario.agents}
        for spec in scenario.agents:
            np.testing.assert_allclose(first[spec.id][:3], spec.start)
        hover = {a: plant.dynamics.hover_input() for a in first}
        states, status, info = plant.step(hover)
        assert status is ExitStatus.RUNNING
        assert info.time == plant.time == scenario.mpc.dt
        assert set(plant.pairs) == {("a1", "a2")}
        again = plant.reset(seed=0)
        assert plant.time == 0.0
        for a in first:
            np.testing.assert_array_equal(again[a], first[a])
