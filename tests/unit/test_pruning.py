"""Neighbour pruning: a sound clearance check, missed neighbours added, far ones pruned."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints import DRCVaRConstraint, NeighbourForecast
from riskmpc.control.clearance import clearance
from riskmpc.control.mpc import MPCController
from riskmpc.control.protocol import PeriodProblem
from riskmpc.control.pruning import PrunedController
from riskmpc.dynamics import DoubleIntegrator
from riskmpc.geometry import Polytope, box, point_distance
from riskmpc.risk import worst_case_cvar
from riskmpc.types import SolveStatus

T, NS, DT = 8, 4, 0.1
ALPHA, THETA, DMIN = 0.2, 0.02, 0.3


def _forecast(centers, rng, spread=0.15, yaw=0.0, size=(2.0, 2.0, 2.0)) -> NeighbourForecast:
    shape = box(np.asarray(size), yaw=yaw)
    samples = rng.normal(0.0, spread, (T, NS, 3))
    weights = np.full((T, NS), 1.0 / NS)
    centers = np.broadcast_to(np.asarray(centers, float), (T, 3)).copy()
    return NeighbourForecast(centers, shape.A, shape.b, samples, weights)


def _random_case(rng):
    """A neighbour box and agent positions near its boundary (inside, at, beyond d_min)."""
    forecast = _forecast(rng.normal(size=3), rng, yaw=rng.uniform(-np.pi, np.pi))
    directions = rng.normal(size=(T, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    positions = forecast.centers + directions * rng.uniform(0.5, 3.0, (T, 1))
    return forecast, positions


def test_clearance_never_exceeds_the_exact_distance_margin():
    rng = np.random.default_rng(1)
    for _ in range(20):
        forecast, positions = _random_case(rng)
        bound = clearance(positions, forecast, THETA, ALPHA, DMIN)
        shape = Polytope(forecast.A, forecast.b)
        for l in range(T):
            offsets = np.vstack([np.zeros(3), forecast.samples[l]])
            exact = min(
                point_distance(positions[l] - forecast.centers[l] - w, shape) for w in offsets
            )
            assert bound[l] <= exact - DMIN - THETA / ALPHA + 1e-9


def test_nonnegative_clearance_implies_the_worst_case_cvar_bound():
    """The sufficient condition against the independent Wasserstein-CVaR evaluator."""
    rng = np.random.default_rng(2)
    passed = failed_and_unsafe = 0
    for _ in range(25):
        forecast, positions = _random_case(rng)
        bound = clearance(positions, forecast, THETA, ALPHA, DMIN)
        shape = Polytope(forecast.A, forecast.b)
        for l in range(T):
            value = worst_case_cvar(
                positions[l],
                shape,
                forecast.centers[l],
                forecast.samples[l],
                ALPHA,
                THETA,
                DMIN,
                weights=forecast.weights[l],
            )
            if bound[l] >= 0:
                assert value <= 1e-9, (bound[l], value)
                passed += 1
            elif value > 0:
                failed_and_unsafe += 1
    assert passed > 30 and failed_and_unsafe > 30  # both sides of the threshold are sampled


def test_warm_up_forecast_is_checked_against_the_prediction_alone():
    """With no samples yet (zero weights) only w = 0 counts and theta is 0 (warm-up rule)."""
    rng = np.random.default_rng(3)
    forecast = _forecast([0.0, 0.0, 0.0], rng)
    empty = NeighbourForecast(
        forecast.centers, forecast.A, forecast.b, forecast.samples + 5.0, np.zeros((T, NS))
    )
    positions = np.tile([1.0 + DMIN + 0.05, 0.0, 0.0], (T, 1))  # 0.05 m beyond d_min of a face
    np.testing.assert_allclose(clearance(positions, empty, THETA, ALPHA, DMIN), 0.05)


def test_clearance_reads_rows_of_any_scale_and_only_samples_with_weight():
    """A box written with rows scaled by 0.5-3 has the same clearance; a sample of weight 0 (a
    step's unused slots) never counts, and only a step without any sample drops theta."""
    rng = np.random.default_rng(4)
    forecast = _forecast([0.0, 0.0, 0.0], rng, spread=0.05)
    scale = rng.uniform(0.5, 3.0, len(forecast.b))
    scaled = dataclasses.replace(forecast, A=forecast.A * scale[:, None], b=forecast.b * scale)
    positions = np.tile([1.0 + DMIN + 0.5, 0.2, -0.1], (T, 1))
    np.testing.assert_allclose(
        clearance(positions, scaled, THETA, ALPHA, DMIN),
        clearance(positions, forecast, THETA, ALPHA, DMIN),
        atol=1e-12,
    )
    samples, weights = forecast.samples.copy(), forecast.weights.copy()
    samples[:, 0] = [1.4, 0.0, 0.0]  # would bring the box up to the agent
    weights[:, 0] = 0.0
    weights[:, 1:] = 1.0 / (NS - 1)
    weights[0] = 0.0  # step 1: no samples yet
    partial = dataclasses.replace(forecast, samples=samples, weights=weights)
    got = clearance(positions, partial, THETA, ALPHA, DMIN)
    np.testing.assert_allclose(got[0], 0.5, atol=1e-12)  # the nominal box alone, theta = 0
    face = 1.0 + DMIN + 0.5 - 1.0 - np.max(samples[1:, 1:, 0], axis=1)
    np.testing.assert_allclose(
        got[1:], np.minimum(face, 1.0 + DMIN + 0.5 - 1.0) - DMIN - THETA / ALPHA
    )


def _controllers(**mpc):
    def build(k: int) -> MPCController:
        return MPCController(
            DoubleIntegrator(dim=3, max_accel=3.0, max_speed=3.0),
            MPCConfig(horizon=T, dt=DT, **mpc),
            SolverConfig(),
            DRCVaRConstraint(NS),
            n_neighbours=k,
            n_samples=NS,
        )

    return build


START = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0])
GOAL = np.array([8.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_a_pruned_neighbour_the_plan_approaches_is_constrained_and_the_period_solved_again():
    rng = np.random.default_rng(4)
    # A box on the straight path, 2.6 m ahead: the unconstrained plan (1.6 m at 2 m/s and
    # more) runs into it. reach 0 prunes every neighbour the agent is not already close to.
    ahead = _forecast([2.6, 0.3, 0.0], rng, spread=0.05, size=(1.0, 1.0, 1.0))
    controller = PrunedController(_controllers(), 1, reach_m=0.0)
    result = controller.step(PeriodProblem(START, GOAL, [ahead], THETA, ALPHA, DMIN))
    assert result.status is SolveStatus.OK
    assert result.pruning_resolves == 1 and result.active_neighbours == (0,)
    shape = Polytope(ahead.A, ahead.b)
    for l in range(1, T + 1):
        data = ahead.at(l, THETA, ALPHA, DMIN)
        value = worst_case_cvar(
            result.states[l, :3], shape, data.center, data.samples, ALPHA, THETA, DMIN
        )
        assert value <= 1e-5
    # The unconstrained plan of the same period would have violated the check.
    alone = _controllers()(0).step(PeriodProblem(START, GOAL, [], THETA, ALPHA, DMIN))
    assert clearance(alone.states[1:, :3], ahead, THETA, ALPHA, DMIN).min() < 0


def test_far_neighbours_are_pruned_without_changing_the_plan():
    rng = np.random.default_rng(5)
    far = [_forecast([4.0, 30.0 * s, 0.0], rng) for s in (1.0, -1.0)]
    near = _forecast([4.0, 2.5, 0.0], rng)
    pruned = PrunedController(_controllers(), 3, reach_m=3.0)
    full = PrunedController(_controllers(), 3, reach_m=None)
    x_pruned = x_full = START
    for _ in range(3):
        a = pruned.step(PeriodProblem(x_pruned, GOAL, [far[0], near, far[1]], THETA, ALPHA, DMIN))
        b = full.step(PeriodProblem(x_full, GOAL, [far[0], near, far[1]], THETA, ALPHA, DMIN))
        assert a.status is b.status is SolveStatus.OK
        assert a.active_neighbours == (1,) and b.active_neighbours == (0, 1, 2)
        # The far constraints are slack; only the tiny dual regularisation differs.
        np.testing.assert_allclose(a.states, b.states, atol=1e-5)
        x_pruned, x_full = a.states[1], b.states[1]


def test_the_active_set_may_change_between_periods_and_keeps_the_warm_start():
    rng = np.random.default_rng(6)
    neighbour = _forecast([3.5, 2.2, 0.0], rng)
    controller = PrunedController(_controllers(), 1, reach_m=1.5)
    first = controller.step(PeriodProblem(START, GOAL, [neighbour], THETA, ALPHA, DMIN))
    assert first.active_neighbours == ()
    closer = np.array([1.5, 0.0, 0.0, 2.0, 0.0, 0.0])
    second = controller.step(PeriodProblem(closer, GOAL, [neighbour], THETA, ALPHA, DMIN))
    assert second.active_neighbours == (0,) and second.status is SolveStatus.OK
    # The states of the new NLP's start came from the first plan, shifted by one step.
    lay = controller.controller_for(1).variable_layout
    np.testing.assert_array_equal(lay.get(second.record.initial_guess, "x.1"), first.states[2])


def test_pruning_rejects_a_negative_reach():
    with pytest.raises(ValueError, match="reach_m"):
        PrunedController(_controllers(), 1, reach_m=-1.0)


def test_a_fallback_plan_is_checked_against_the_pruned_neighbours_too(monkeypatch):
    rng = np.random.default_rng(6)
    far = _forecast([4.0, 30.0, 0.0], rng)
    controller = PrunedController(_controllers(fallback="checked"), 1, reach_m=0.0)
    ok = controller.step(PeriodProblem(START, GOAL, [far], THETA, ALPHA, DMIN))
    assert ok.status is SolveStatus.OK and ok.active_neighbours == ()
    inner = controller.controller_for(0)
    solve = inner.solve
    monkeypatch.setattr(
        inner,
        "solve",
        lambda p, g, previous_time_s=0.0: dataclasses.replace(
            solve(p, g, previous_time_s), status=SolveStatus.FAILED
        ),
    )
    # Now predicted on the rest of the plan, yet not close enough to be constrained (reach 0):
    # only the check of the fallback plan sees it.
    ahead = _forecast(ok.states[4, :3], rng, spread=0.05, size=(0.5, 0.5, 0.5))
    x = ok.states[1]
    result = controller.step(PeriodProblem(x, GOAL, [ahead], THETA, ALPHA, DMIN))
    assert result.active_neighbours == ()
    assert result.status is SolveStatus.FALLBACK_BRAKE
    np.testing.assert_allclose(result.command, inner.dynamics.brake_input(x))


def test_a_fresh_pruned_controller_restored_from_a_snapshot_plans_as_the_original():
    """The snapshot holds the NLP of the neighbours constrained last (here 1 of 3): restored
    into a controller that never built it, the next period is the same, bit for bit."""
    rng = np.random.default_rng(5)
    far = [_forecast([4.0, 30.0 * s, 0.0], rng) for s in (1.0, -1.0)]
    near = _forecast([4.0, 2.5, 0.0], rng)
    problem = PeriodProblem(START, GOAL, [far[0], near, far[1]], THETA, ALPHA, DMIN)
    original = PrunedController(_controllers(), 3, reach_m=3.0)
    first = original.step(problem)
    assert first.active_neighbours == (1,) and first.status is SolveStatus.OK
    copy = PrunedController(_controllers(), 3, reach_m=3.0)
    copy.restore(original.snapshot())
    later = dataclasses.replace(problem, x0=first.states[1])
    again, moved = original.step(later), copy.step(later)
    np.testing.assert_array_equal(again.record.initial_guess, moved.record.initial_guess)
    np.testing.assert_array_equal(again.command, moved.command)
    cold = PrunedController(_controllers(), 3, reach_m=3.0).step(later)
    assert not np.array_equal(cold.record.initial_guess, moved.record.initial_guess)
