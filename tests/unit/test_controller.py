"""The MPC controller: plans obey the model and the risk bound, the NLP is built once, fallbacks."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints import DeterministicConstraint, DRCVaRConstraint, NeighbourForecast
from riskmpc.control.mpc import MPCController
from riskmpc.control.protocol import PeriodProblem
from riskmpc.dynamics import DoubleIntegrator
from riskmpc.geometry import Polytope, box, point_distance
from riskmpc.risk import worst_case_cvar
from riskmpc.types import LambdaSharing, SolveStatus

T, NS, DT = 8, 4, 0.1
ALPHA, THETA, DMIN = 0.2, 0.02, 0.3


def _forecast(center, rng=None, n_samples=NS, size=(2.0, 2.0, 2.0)) -> NeighbourForecast:
    shape = box(size)
    rng = rng or np.random.default_rng(0)
    samples = rng.normal(0.0, 0.15, (T, n_samples, 3)) * np.linspace(0.2, 1.0, T)[:, None, None]
    weights = np.full((T, n_samples), 1.0 / n_samples)
    return NeighbourForecast(np.tile(center, (T, 1)), shape.A, shape.b, samples, weights)


def _controller(constraint, n_samples=NS, **mpc) -> MPCController:
    return MPCController(
        DoubleIntegrator(dim=3, max_accel=3.0, max_speed=3.0),
        MPCConfig(horizon=T, dt=DT, **mpc),
        SolverConfig(),
        constraint,
        n_neighbours=1,
        n_samples=n_samples,
    )


def _start():
    return np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0])


def _goal():
    return np.array([6.0, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("sharing", list(LambdaSharing))
def test_solved_plans_satisfy_the_worst_case_cvar_bound_independently(sharing):
    controller = _controller(DRCVaRConstraint(NS, sharing))
    forecast = _forecast(np.array([2.0, 0.6, 0.0]))
    result = controller.step(PeriodProblem(_start(), _goal(), [forecast], THETA, ALPHA, DMIN))
    assert result.status is SolveStatus.OK
    shape = Polytope(forecast.A, forecast.b)
    for l in range(1, T + 1):
        z = result.states[l, :3]
        bound = worst_case_cvar(
            z,
            shape,
            forecast.centers[l - 1],
            forecast.samples[l - 1],
            ALPHA,
            THETA,
            DMIN,
            weights=forecast.weights[l - 1],
        )
        assert bound <= 1e-5, (l, bound)
    # The obstacle actually bends the path (the test is not vacuous).
    free = _controller(DRCVaRConstraint(NS, sharing)).step(
        PeriodProblem(
            _start(), _goal(), [_forecast(np.array([50.0, 50.0, 0.0]))], THETA, ALPHA, DMIN
        )
    )
    assert np.max(np.abs(result.states[:, :3] - free.states[:, :3])) > 0.05


def test_deterministic_plan_keeps_d_min_from_the_predicted_shape():
    controller = _controller(DeterministicConstraint(), n_samples=1)
    forecast = _forecast(np.array([2.0, 0.6, 0.0]), n_samples=1)
    result = controller.step(PeriodProblem(_start(), _goal(), [forecast], 0.0, ALPHA, DMIN))
    assert result.status is SolveStatus.OK
    shape = Polytope(forecast.A, forecast.b)
    distances = [
        point_distance(result.states[l, :3], shape.translate(forecast.centers[l - 1]))
        for l in range(1, T + 1)
    ]
    assert min(distances) >= DMIN - 1e-6
    assert min(distances) <= DMIN + 0.05  # active: the plan hugs the margin


def test_plan_follows_the_exact_double_integrator_discretisation():
    controller = _controller(DRCVaRConstraint(NS))
    result = controller.step(
        PeriodProblem(_start(), _goal(), [_forecast(np.array([2.0, 0.6, 0.0]))], THETA, ALPHA, DMIN)
    )
    x, u = result.states, result.inputs
    # Exact zero-order-hold solution of p'' = a (RK4 happens to be exact here too).
    p_next = x[:-1, :3] + DT * x[:-1, 3:] + 0.5 * DT**2 * u
    v_next = x[:-1, 3:] + DT * u
    np.testing.assert_allclose(x[1:, :3], p_next, atol=1e-7)
    np.testing.assert_allclose(x[1:, 3:], v_next, atol=1e-7)
    assert np.all(np.abs(u) <= 3.0 + 1e-7)
    np.testing.assert_allclose(result.command, u[0])


def test_the_nlp_is_built_once_and_only_re_solved(monkeypatch):
    controller = _controller(DRCVaRConstraint(NS))
    calls = []
    monkeypatch.setattr(ca, "nlpsol", lambda *a, **k: calls.append(a))
    x = _start()
    for _ in range(3):
        forecast = _forecast(np.array([2.0, 0.6, 0.0]))
        result = controller.step(PeriodProblem(x, _goal(), [forecast], THETA, ALPHA, DMIN))
        assert result.status is SolveStatus.OK
        x = result.states[1]
    assert calls == []


def test_warm_start_is_the_previous_solution_shifted_by_one_step():
    controller = _controller(DRCVaRConstraint(NS))
    forecast = _forecast(np.array([2.0, 0.6, 0.0]))
    first = controller.step(PeriodProblem(_start(), _goal(), [forecast], THETA, ALPHA, DMIN))
    second = controller.step(
        PeriodProblem(first.states[1], _goal(), [forecast], THETA, ALPHA, DMIN)
    )
    layout = controller.variable_layout
    guess = second.record.initial_guess
    for l in range(1, T):
        np.testing.assert_allclose(layout.get(guess, f"x.{l}"), first.states[l + 1])
        np.testing.assert_allclose(layout.get(guess, f"u.{l - 1}"), first.inputs[l])
    np.testing.assert_allclose(layout.get(guess, f"x.{T}"), first.states[T])


def test_failed_solves_fall_back_to_the_shifted_plan_then_to_braking():
    """The unchecked (shifted) fallback follows the last plan even into a predicted shape."""
    controller = _controller(DRCVaRConstraint(NS), fallback="shifted")
    # The robot sits deep inside a huge neighbour shape: no plan can leave it in time.
    trapped = _forecast(np.array([0.0, 0.0, 0.0]), size=(40.0, 40.0, 40.0))
    fine = _forecast(np.array([2.0, 0.6, 0.0]))
    x0 = _start()

    brake = controller.step(PeriodProblem(x0, _goal(), [trapped], THETA, ALPHA, DMIN))
    assert brake.status is SolveStatus.FALLBACK_BRAKE
    assert brake.solver_status != "Solve_Succeeded"
    np.testing.assert_allclose(brake.command, controller.dynamics.brake_input(x0))

    ok = controller.step(PeriodProblem(x0, _goal(), [fine], THETA, ALPHA, DMIN))
    assert ok.status is SolveStatus.OK
    shifted = controller.step(PeriodProblem(ok.states[1], _goal(), [trapped], THETA, ALPHA, DMIN))
    assert shifted.status is SolveStatus.FALLBACK_SHIFTED
    np.testing.assert_allclose(shifted.command, ok.inputs[1])
    np.testing.assert_allclose(shifted.states[1:T], ok.states[2:])
    assert np.all(np.isfinite(shifted.command))


def test_an_unavailable_linear_solver_is_reported_at_construction():
    with pytest.raises(ValueError, match="solver.linear_solver: IPOPT cannot load 'ma27'"):
        MPCController(
            DoubleIntegrator(dim=3),
            MPCConfig(horizon=T),
            SolverConfig(linear_solver="ma27"),
            DeterministicConstraint(),
            n_neighbours=1,
        )


def test_wrong_neighbour_count_is_rejected():
    controller = _controller(DRCVaRConstraint(NS))
    with pytest.raises(ValueError, match="expected 1 neighbours, got 0"):
        controller.step(PeriodProblem(_start(), _goal(), [], THETA, ALPHA, DMIN))


def _failing(controller, monkeypatch):
    """Make every later solve of `controller` report failure (its point is the real one)."""
    solve = controller.solve

    def failed(params, guess, previous_time_s=0.0):
        return dataclasses.replace(solve(params, guess, previous_time_s), status=SolveStatus.FAILED)

    monkeypatch.setattr(controller, "solve", failed)


@pytest.mark.parametrize("mode", ["shifted", "checked"])
def test_checked_fallback_brakes_once_the_shifted_plan_meets_a_predicted_shape(mode, monkeypatch):
    controller = _controller(DRCVaRConstraint(NS), fallback=mode)
    far = _forecast(np.array([30.0, 30.0, 0.0]))
    ok = controller.step(PeriodProblem(_start(), _goal(), [far], THETA, ALPHA, DMIN))
    assert ok.status is SolveStatus.OK
    _failing(controller, monkeypatch)

    # Nothing near the plan: both modes follow it.
    first = controller.step(PeriodProblem(ok.states[1], _goal(), [far], THETA, ALPHA, DMIN))
    assert first.status is SolveStatus.FALLBACK_SHIFTED
    np.testing.assert_allclose(first.command, ok.inputs[1])

    # A shape now predicted on the rest of that plan (the check may see more than the NLP).
    on_path = _forecast(ok.states[5, :3], size=(0.5, 0.5, 0.5))
    rest = first.states[2:, :3]
    assert (
        min(point_distance(z, box((0.5, 0.5, 0.5)).translate(ok.states[5, :3])) for z in rest)
        < DMIN
    )
    x = first.states[1]
    second = controller.step(
        PeriodProblem(x, _goal(), [far], THETA, ALPHA, DMIN), fallback_check=[far, on_path]
    )
    if mode == "shifted":
        assert second.status is SolveStatus.FALLBACK_SHIFTED
        np.testing.assert_allclose(second.command, ok.inputs[2])
    else:
        assert second.status is SolveStatus.FALLBACK_BRAKE
        np.testing.assert_allclose(second.command, controller.dynamics.brake_input(x))
