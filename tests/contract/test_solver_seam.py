"""The solver seam: every controller a scenario can build satisfies `Controller`, names its
path by `SolverPath`, and answers `replay` (ORCA by saying it has nothing to solve again)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import require
from riskmpc.config import load_scenario, solver_path
from riskmpc.control.protocol import Controller
from riskmpc.runner import make_agent_controller, make_dynamics
from riskmpc.types import SolverPath

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"

PATHS = {
    SolverPath.HALFSPACE: {},
    SolverPath.IPOPT: {"solver.nlp_solver": "ipopt"},
    SolverPath.FATROP: {"solver.nlp_solver": "fatrop"},
    SolverPath.ORCA: {"risk.mode": "orca"},
}


@pytest.mark.parametrize("path", list(PATHS), ids=str)
def test_every_controller_a_scenario_builds_meets_the_protocol_and_names_its_path(path):
    if path is SolverPath.ORCA:
        require("pyrvo")
    scenario = load_scenario(CROSSING, PATHS[path])
    controller = make_agent_controller(scenario, make_dynamics(scenario.model), "a2")
    assert isinstance(controller, Controller)
    assert solver_path(scenario) is path
    assert controller.solver_path is path
    assert str(np.array(controller.solver_path)) == path.value  # as the audit record stores it


def test_orca_says_it_has_no_solve_to_replay():
    require("pyrvo")
    scenario = load_scenario(CROSSING, {"risk.mode": "orca"})
    controller = make_agent_controller(scenario, make_dynamics(scenario.model))
    with pytest.raises(ValueError, match="no solve to repeat"):
        controller.replay({}, 0)
