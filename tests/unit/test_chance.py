"""The chance-constrained baseline: its margin against Monte Carlo, its exact distance against a
brute force over normals, and a closed-loop run in chance mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from riskmpc.config import ScenarioError, load_scenario
from riskmpc.constraints import NeighbourForecast
from riskmpc.control.certificate import InflatedForecasts, certify
from riskmpc.geometry.gaussian import ellipsoid_root, gaussian_distance, gaussian_moments
from riskmpc.geometry.inflated import BoxFrame
from riskmpc.geometry.polytope import yaw_matrix
from riskmpc.records.metrics import summarize
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.types import ExitStatus, Mode

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
HALF = np.array([0.5, 0.3, 0.2])
D_MIN = 0.3


def _exact_moments(rng, mean, cov, n):
    """n samples whose equal-weight mean and covariance are exactly `mean` and `cov`."""
    raw = rng.normal(size=(n, 3))
    raw -= raw.mean(axis=0)
    raw = raw @ np.linalg.inv(np.linalg.cholesky(raw.T @ raw / n)).T  # identity covariance
    return mean + raw @ np.linalg.cholesky(cov).T


def _forecast(samples, center=(0.0, 0.0, 0.0)):
    n = len(samples)
    centers = np.asarray(center, float)[None]
    return NeighbourForecast.of_box(centers, 2 * HALF, 0.0, samples[None], np.full((1, n), 1 / n))


@pytest.mark.parametrize("alpha", [0.05, 0.2])
def test_the_chance_half_space_holds_with_probability_alpha_by_monte_carlo(alpha):
    """On the boundary of its half-space, the plane is crossed (the neighbour's box comes
    within d_min of it) with probability alpha under the Gaussian errors, and the box comes
    within d_min of the point itself at most that often."""
    rng = np.random.default_rng(3)
    mean = np.array([0.1, -0.05, 0.02])
    A = rng.normal(scale=0.12, size=(3, 3))
    cov = A @ A.T + 1e-3 * np.eye(3)
    samples = _exact_moments(rng, mean, cov, 50)
    np.testing.assert_allclose(gaussian_moments(samples, np.full(50, 1 / 50))[1], cov, atol=1e-12)
    inflated = InflatedForecasts.from_forecasts(
        [_forecast(samples)], 0.0, alpha, D_MIN, Mode.CHANCE, 1
    )
    draws = rng.multivariate_normal(mean, cov, size=400_000)
    for normal in (np.array([1.0, 0, 0]), np.array([0.6, 0.64, 0.48])):
        n = normal / np.linalg.norm(normal)
        offset = inflated.halfspace_offsets(n[None, None])[0, 0]
        point = n * offset  # n^T point = offset: on the boundary
        crossed = draws @ n > n @ point - HALF @ np.abs(n) - D_MIN
        se = np.sqrt(alpha * (1 - alpha) / len(draws))
        assert abs(crossed.mean() - alpha) < 5 * se
        # The neighbour's box at its true position, against the point: closer than d_min.
        gap = np.linalg.norm(np.maximum(np.abs(point - draws) - HALF, 0.0), axis=1)
        assert (gap < D_MIN).mean() <= alpha + 5 * se
        certificate = certify(point[None], inflated, n[None, None], tolerance=1e-9)
        assert certificate.min_slack > -1e-9


def test_the_exact_chance_distance_is_the_best_half_space_by_an_independent_search():
    """dist(r, O ⊕ E) = max over ||n|| <= 1 of g(n) = n^T (r - mu) - h_O(n) - ||L n|| (concave):
    the cone program's bound matches that maximum found by SciPy from the best of 200 000
    random normals, and is never above it."""
    rng = np.random.default_rng(8)
    normals = rng.normal(size=(200_000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    for _ in range(25):
        frame = BoxFrame(yaw_matrix(rng.uniform(-np.pi, np.pi)), rng.uniform(0.1, 0.8, size=3))
        A = rng.normal(scale=rng.choice([1e-4, 0.05, 0.3]), size=(3, 3))
        mean, root = rng.normal(scale=0.1, size=3), ellipsoid_root(A @ A.T, rng.uniform(0.05, 0.5))
        point = rng.normal(scale=2.0, size=3)

        def g(n, frame=frame, mean=mean, root=root, point=point):
            n = np.atleast_2d(n)
            box_support = np.abs(n @ frame.rotation) @ frame.half
            return n @ (point - mean) - box_support - np.linalg.norm(n @ root.T, axis=1)

        start = normals[np.argmax(g(normals))]
        search = minimize(
            lambda n: -g(n)[0],
            start,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda n: 1.0 - n @ n}],
            options={"ftol": 1e-12, "maxiter": 500},
        )
        best = max(-search.fun, float(g(start)[0]))
        found = gaussian_distance(point, frame, mean, root, np.array([1.0, 0.0, 0.0]))
        assert found.solved
        if best > 1e-6:
            # g at a unit normal: a bound, never above the maximum, and as high as the search's.
            np.testing.assert_allclose(np.linalg.norm(found.normal), 1.0, atol=1e-12)
            assert found.lower == pytest.approx(float(g(found.normal)[0]), abs=1e-12)
            assert found.lower >= best - 1e-5  # 0.01 mm
        else:  # inside K: no positive bound
            assert found.lower <= 1e-6


def test_no_samples_make_the_chance_constraint_the_deterministic_one():
    forecast = NeighbourForecast.of_box(
        np.zeros((2, 3)), 2 * HALF, 0.0, np.zeros((2, 4, 3)), np.zeros((2, 4))
    )
    normals = np.tile([0.0, 0.6, 0.8], (1, 2, 1))
    chance = InflatedForecasts.from_forecasts([forecast], 0.0, 0.1, D_MIN, Mode.CHANCE, 2)
    plain = InflatedForecasts.from_forecasts([forecast], 0.0, 0.1, D_MIN, Mode.DETERMINISTIC, 2)
    np.testing.assert_allclose(chance.halfspace_offsets(normals), plain.halfspace_offsets(normals))


def test_chance_mode_is_refused_on_the_nlp_path():
    with pytest.raises(ScenarioError, match="risk.mode: chance runs on the halfspace path only"):
        load_scenario(CROSSING, {"risk.mode": "chance", "solver.nlp_solver": "ipopt"})


def test_the_crossing_in_chance_mode_reaches_its_goals_certified():
    scenario = load_scenario(
        CROSSING,
        {"risk.mode": "chance", "noise.observation_std": 0.05, "noise.prediction_std": 0.05},
    )
    result = run_scenario(scenario)
    summary = summarize(result.rollout)
    assert result.rollout.exit_status is ExitStatus.GOAL_REACHED
    assert summary["certified_share"] >= 0.95
    assert summary["min_point_to_shape_m"] >= D_MIN - 0.05
    assert all(c.constraint.name == "chance" for c in result.controllers.values())
