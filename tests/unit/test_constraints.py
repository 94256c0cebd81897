"""Collision constraints against exact distances and the independent worst-case CVaR evaluator.

Trick used throughout: make d_min a decision variable and maximise it subject to one
constraint object at a fixed point z_i. The optimum d* is the largest margin the constraint
certifies, so "feasible exactly when dist >= d_min" becomes "d* == dist", and soundness of a
DR-CVaR variant becomes "the evaluator's worst-case CVaR at d_min = d* is <= 0".
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from riskmpc.config import SupportConfig
from riskmpc.constraints import (
    DeterministicConstraint,
    DRCVaRConstraint,
    NeighbourData,
    NeighbourSymbols,
    PolyhedralDRCVaRConstraint,
    effective_samples,
)
from riskmpc.geometry import Polytope, box, point_distance
from riskmpc.risk import worst_case_cvar
from riskmpc.solvers.nlp import ProblemBuilder
from riskmpc.types import LambdaSharing


def _data(rng, n_samples=6, spread=0.4, theta=0.05, alpha=0.2) -> tuple[np.ndarray, NeighbourData]:
    shape = box(rng.uniform(0.5, 2.0, 3), yaw=rng.uniform(-np.pi, np.pi))
    center = rng.normal(0, 1, 3)
    direction = rng.normal(0, 1, 3)
    z_i = center + direction / np.linalg.norm(direction) * rng.uniform(1.5, 3.0)
    samples = rng.normal(0, spread, (n_samples, 3)) + rng.normal(0, spread, 3)
    weights = np.full(n_samples, 1.0 / n_samples)
    return z_i, NeighbourData(center, shape.A, shape.b, samples, weights, theta, alpha, 0.0)


def _max_margin(constraint, z_i: np.ndarray, data: NeighbourData) -> float:
    """The largest d_min for which the constraint is feasible at z_i (a convex program)."""
    nb = ProblemBuilder()
    d = nb.variable("d", (1,), lb=-50.0, ub=50.0)
    sym = NeighbourSymbols(
        center=ca.DM(data.center),
        A=ca.DM(data.A),
        b=ca.DM(data.b),
        samples=ca.DM(data.samples),
        weights=ca.DM(data.weights),
        theta=ca.DM(data.theta),
        alpha=ca.DM(data.alpha),
        d_min=d,
    )
    constraint.add(nb, "c", ca.DM(z_i), sym)
    nb.add_cost(-d)
    lbx, ubx, lbg, ubg = nb.bounds()
    guess = np.zeros(nb.x_layout.size)
    for name, value in constraint.initial_guess("c", z_i, data).items():
        nb.x_layout.set(guess, name, value)
    nlp = nb.nlp()
    solver = ca.nlpsol(
        "m",
        "ipopt",
        nlp,
        {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-10,
            "ipopt.constr_viol_tol": 1e-10,
        },
    )
    sol = solver(x0=guess, p=ca.DM.zeros(nlp["p"].shape), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    assert solver.stats()["success"], solver.stats()["return_status"]
    g = np.asarray(sol["g"]).ravel()
    assert np.all(g <= ubg + 1e-8) and np.all(g >= lbg - 1e-8)
    return float(nb.x_layout.get(np.asarray(sol["x"]).ravel(), "d")[0])


def _evaluator(z_i, data: NeighbourData, d_min: float, support=None) -> float:
    return worst_case_cvar(
        z_i,
        Polytope(data.A, data.b),
        data.center,
        data.samples,
        data.alpha,
        data.theta,
        d_min,
        weights=data.weights,
        support=support,
    )


@pytest.mark.parametrize("seed", range(6))
def test_deterministic_dual_is_feasible_exactly_up_to_the_true_distance(seed):
    rng = np.random.default_rng(seed)
    z_i, data = _data(rng)
    true = point_distance(z_i, Polytope(data.A, data.b).translate(data.center))
    np.testing.assert_allclose(_max_margin(DeterministicConstraint(), z_i, data), true, atol=1e-6)


def test_deterministic_dual_certifies_nothing_inside_the_shape():
    shape = box([2.0, 2.0, 2.0])
    data = NeighbourData(np.zeros(3), shape.A, shape.b, np.zeros((1, 3)), np.ones(1), 0.0, 0.1, 0.0)
    margin = _max_margin(DeterministicConstraint(), np.array([0.3, -0.2, 0.1]), data)
    assert margin == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("sharing", list(LambdaSharing))
@pytest.mark.parametrize("seed", range(5))
def test_drcvar_margin_is_sound_for_the_independent_evaluator(seed, sharing):
    rng = np.random.default_rng(100 + seed)
    z_i, data = _data(rng)
    margin = _max_margin(DRCVaRConstraint(len(data.samples), sharing), z_i, data)
    # Sound: at d_min = margin the worst-case CVaR (exact distances, LP) is <= 0.
    assert _evaluator(z_i, data, margin) <= 1e-6
    # Not vacuous: the certified margin is below the closest distance to any shifted shape.
    shifted = [
        point_distance(z_i, Polytope(data.A, data.b).translate(data.center + w))
        for w in data.samples
    ]
    assert margin <= min(shifted) + 1e-6


@pytest.mark.parametrize("seed", range(5))
def test_per_sample_lambda_is_exact_and_shared_lambda_conservative(seed):
    rng = np.random.default_rng(200 + seed)
    z_i, data = _data(rng)
    n = len(data.samples)
    shared = _max_margin(DRCVaRConstraint(n, LambdaSharing.SHARED), z_i, data)
    per_sample = _max_margin(DRCVaRConstraint(n, LambdaSharing.PER_SAMPLE), z_i, data)
    # The largest d_min the evaluator accepts, found by root finding on the evaluator alone.
    exact = brentq(lambda d: _evaluator(z_i, data, d), 0.0, 20.0, xtol=1e-10)
    # With support R^3 and one lambda per sample, max_lambda g_n = min(1, lambda_theta) d_n, so
    # the constraint coincides with the evaluator's dual; sharing lambda can only lose margin.
    np.testing.assert_allclose(per_sample, exact, atol=1e-5)
    assert shared <= per_sample + 1e-6


def test_drcvar_with_one_zero_sample_and_no_radius_is_the_deterministic_constraint():
    rng = np.random.default_rng(7)
    z_i, data = _data(rng, n_samples=1, theta=0.0)
    data = NeighbourData(data.center, data.A, data.b, np.zeros((1, 3)), np.ones(1), 0.0, 0.3, 0.0)
    np.testing.assert_allclose(
        _max_margin(DRCVaRConstraint(1), z_i, data),
        _max_margin(DeterministicConstraint(), z_i, data),
        atol=1e-6,
    )


def test_warm_up_rule_turns_empty_sample_sets_into_the_deterministic_case():
    samples, weights, theta = effective_samples(np.ones((4, 3)), np.zeros(4), 0.5)
    np.testing.assert_array_equal(samples, np.zeros((4, 3)))
    np.testing.assert_array_equal(weights, [1.0, 0.0, 0.0, 0.0])
    assert theta == 0.0
    kept = effective_samples(np.ones((2, 3)), np.array([0.5, 0.5]), 0.5)
    np.testing.assert_array_equal(kept[1], [0.5, 0.5])
    assert kept[2] == 0.5


def test_samples_moving_the_shape_towards_the_robot_reduce_the_margin():
    shape = box([2.0, 2.0, 2.0])
    z_i = np.array([4.0, 0.0, 0.0])
    margins = []
    for shift in (0.0, 0.5, 1.0):
        samples = np.tile([shift, 0.0, 0.0], (4, 1))
        data = NeighbourData(
            np.zeros(3), shape.A, shape.b, samples, np.full(4, 0.25), 0.0, 0.1, 0.0
        )
        margins.append(_max_margin(DRCVaRConstraint(4), z_i, data))
    # dist = 3 - shift exactly: the sign of the error term lambda^T A w_hat is checked here.
    np.testing.assert_allclose(margins, [3.0, 2.5, 2.0], atol=1e-6)


def test_wasserstein_radius_costs_theta_over_alpha_of_margin_far_from_the_shape():
    shape = box([2.0, 2.0, 2.0])
    z_i = np.array([5.0, 0.0, 0.0])
    data = NeighbourData(
        np.zeros(3), shape.A, shape.b, np.zeros((2, 3)), np.full(2, 0.5), 0.1, 0.2, 0.0
    )
    # One unit of transport moves the loss by one unit (dist is 1-Lipschitz), so the worst case
    # spends the whole budget theta on the alpha tail: margin = dist - theta / alpha.
    np.testing.assert_allclose(_max_margin(DRCVaRConstraint(2), z_i, data), 4.0 - 0.5, atol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_polyhedral_support_is_sound_and_never_more_conservative(seed):
    rng = np.random.default_rng(300 + seed)
    z_i, data = _data(rng, spread=0.2, theta=0.2)
    n = len(data.samples)
    half = float(np.max(np.abs(data.samples))) + 0.05
    support = SupportConfig.box(half)
    omega = Polytope(np.asarray(support.C), np.asarray(support.h))
    free = _max_margin(DRCVaRConstraint(n), z_i, data)
    tight = _max_margin(PolyhedralDRCVaRConstraint(n, support), z_i, data)
    assert tight >= free - 1e-6
    assert _evaluator(z_i, data, tight, support=omega) <= 1e-5


def test_polyhedral_support_with_a_huge_box_equals_free_support():
    rng = np.random.default_rng(11)
    z_i, data = _data(rng)
    n = len(data.samples)
    free = _max_margin(DRCVaRConstraint(n), z_i, data)
    huge = _max_margin(PolyhedralDRCVaRConstraint(n, SupportConfig.box(1e3)), z_i, data)
    np.testing.assert_allclose(huge, free, atol=1e-5)


def test_constraint_rejects_zero_samples():
    with pytest.raises(ValueError, match="n_samples"):
        DRCVaRConstraint(0)
