"""The do-mpc reference formulation against our own controller, a second independent formulation."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import require

require("do_mpc")

from riskmpc.bench.paper_stack import PaperStackController  # noqa: E402
from riskmpc.config import MPCConfig, SolverConfig  # noqa: E402
from riskmpc.constraints import DRCVaRConstraint  # noqa: E402
from riskmpc.constraints.base import NeighbourForecast  # noqa: E402
from riskmpc.control.mpc import MPCController  # noqa: E402
from riskmpc.control.protocol import PeriodProblem  # noqa: E402
from riskmpc.dynamics import DoubleIntegrator, rk4_step  # noqa: E402
from riskmpc.geometry import box  # noqa: E402
from riskmpc.risk import worst_case_cvar  # noqa: E402
from riskmpc.types import SolveStatus  # noqa: E402

T, N_S, DT = 5, 3, 0.1
ALPHA, THETA, D_MIN = 0.1, 1e-3, 0.3
SHAPE = box((2.0, 2.0, 2.0))
GOAL = np.array([4.0, 0.0, 0.0, 0.0, 0.0, 0.0])
# Heading +x at 2 m/s towards a box whose near y-face is at y = 0.2: the plan must swerve to -y
# (going over it in z or braking to a stop are out of reach in 0.5 s), a clear unique optimum.
X0 = np.array([-1.8, 0.0, 0.0, 2.0, 0.0, 0.0])
CENTER = np.array([0.0, 1.2, 0.0])


def _forecast(center: np.ndarray) -> NeighbourForecast:
    rng = np.random.default_rng(0)
    samples = 0.05 * rng.standard_normal((T, N_S, 3))
    return NeighbourForecast(
        centers=np.tile(center, (T, 1)),
        A=SHAPE.A,
        b=SHAPE.b,
        samples=samples,
        weights=np.full((T, N_S), 1.0 / N_S),
    )


@pytest.fixture(scope="module")
def controllers() -> tuple[PaperStackController, MPCController]:
    dyn = DoubleIntegrator(dim=3)
    mpc, solver = MPCConfig(horizon=T, dt=DT), SolverConfig()
    paper = PaperStackController(dyn, mpc, solver, n_neighbours=1, n_samples=N_S)
    ours = MPCController(dyn, mpc, solver, DRCVaRConstraint(N_S), n_neighbours=1, n_samples=N_S)
    return paper, ours


def _assert_same_plan(paper, ours, x0, forecast) -> np.ndarray:
    got = paper.step(PeriodProblem(x0, GOAL, [forecast], THETA, ALPHA, D_MIN))
    ref = ours.step(PeriodProblem(x0, GOAL, [forecast], THETA, ALPHA, D_MIN))
    assert got.status is SolveStatus.OK, got.solver_status
    assert ref.status.value == "ok", ref.solver_status
    np.testing.assert_allclose(got.command, ref.command, atol=1e-4)
    np.testing.assert_allclose(got.states, ref.states, atol=1e-4)
    np.testing.assert_allclose(
        got.inputs, ref.inputs, atol=5e-4
    )  # accelerations: looser than positions
    assert got.states.shape == (T + 1, 6) and got.inputs.shape == (T, 3)
    assert got.iterations > 0 and got.solve_time_s > 0.0
    for l in range(1, T + 1):
        risk = worst_case_cvar(
            got.states[l, :3],
            SHAPE,
            forecast.centers[l - 1],
            forecast.samples[l - 1],
            ALPHA,
            THETA,
            D_MIN,
            weights=forecast.weights[l - 1],
        )
        assert risk <= 1e-6, f"step {l}: worst-case CVaR {risk}"
    return got.command


def test_first_solve_matches_our_controller_and_is_dr_safe(controllers):
    paper, ours = controllers
    paper.reset()
    ours.reset()
    command = _assert_same_plan(paper, ours, X0, _forecast(CENTER))
    # The obstacle is actually avoided sideways: otherwise the comparison would be vacuous.
    assert command[1] < -0.5


def test_warm_started_second_solve_sees_the_new_forecast(controllers):
    """The tvp callback must read the data of this step, not the one the NLP was built with."""
    paper, ours = controllers
    paper.reset()
    ours.reset()
    command = _assert_same_plan(paper, ours, X0, _forecast(CENTER))
    x1 = np.asarray(rk4_step(paper.dynamics, DT)(X0, command)).ravel()
    _assert_same_plan(paper, ours, x1, _forecast(CENTER + np.array([0.2, 0.05, 0.0])))


def test_wrong_neighbour_count_is_rejected(controllers):
    paper, _ = controllers
    with pytest.raises(ValueError, match="neighbours"):
        paper.step(PeriodProblem(X0, GOAL, [], THETA, ALPHA, D_MIN))


def test_bad_sizes_are_rejected():
    with pytest.raises(ValueError, match="n_samples"):
        PaperStackController(DoubleIntegrator(), MPCConfig(), SolverConfig(), 1, 0)


def test_importing_riskmpc_does_not_import_do_mpc():
    code = "import sys, riskmpc; sys.exit('do_mpc' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
