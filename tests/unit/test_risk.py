"""Tests of riskmpc.risk against brute force, explicit distributions and a dual SOCP."""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

from riskmpc.geometry import Polytope, box, box_point_distance
from riskmpc.risk import collision_losses, empirical_cvar, worst_case_cvar

SIZE = np.array([0.4, 0.6, 0.2])  # neighbour box, full side lengths, m
SHAPE = box(SIZE)
D_MIN = 0.5


def _cvar_by_definition(losses: np.ndarray, alpha: float, weights: np.ndarray) -> float:
    """inf_z alpha^-1 E[(X + z)^+] - z, piecewise linear in z: its minimum is at a breakpoint."""
    return float(_objective(losses, alpha, weights, -losses).min())


def _objective(losses, alpha, weights, z):
    """alpha^-1 E[(X + z)^+] - z at each z, shape (n_z,)."""
    return np.maximum(losses[:, None] + z[None, :], 0.0).T @ weights / alpha - z


def test_empirical_cvar_matches_inf_definition() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = rng.integers(1, 12)
        losses = rng.normal(size=n)
        weights = rng.dirichlet(np.ones(n))
        alpha = rng.choice([rng.uniform(0.01, 1.0), 1.0])
        value = empirical_cvar(losses, alpha, weights)
        np.testing.assert_allclose(value, _cvar_by_definition(losses, alpha, weights), atol=1e-12)
        grid = np.linspace(-losses.max() - 1.0, -losses.min() + 1.0, 4001)
        on_grid = _objective(losses, alpha, weights, grid)
        assert on_grid.min() >= value - 1e-12
        assert on_grid.min() <= value + 2.0 * (grid[1] - grid[0]) / alpha


def test_empirical_cvar_is_mean_of_worst_k_when_alpha_n_is_integer() -> None:
    rng = np.random.default_rng(1)
    losses = rng.normal(size=20)
    for k in (1, 3, 10, 20):
        expected = np.sort(losses)[-k:].mean()
        np.testing.assert_allclose(empirical_cvar(losses, k / 20), expected, atol=1e-14)
    np.testing.assert_allclose(empirical_cvar(losses, 1.0), losses.mean(), atol=1e-14)
    # Fractional atom: alpha = 0.125 of 4 atoms is the max plus nothing; 0.375 splits one.
    x = np.array([1.0, 4.0, 2.0, 3.0])
    np.testing.assert_allclose(empirical_cvar(x, 0.375), (4.0 * 0.25 + 3.0 * 0.125) / 0.375)


def test_collision_losses_match_closed_form_box_distance() -> None:
    rng = np.random.default_rng(2)
    point, center = np.array([0.5, 0.3, 0.1]), np.array([0.2, 0.1, 0.0])
    samples = rng.normal(scale=0.4, size=(30, 3))
    losses = collision_losses(point, SHAPE, center, samples, D_MIN)
    expected = D_MIN - box_point_distance(point - samples, SIZE, center)
    np.testing.assert_allclose(losses, expected, atol=1e-8)
    assert np.any(losses == D_MIN)  # some samples put the obstacle over the point


def _straight_moves(point, center, samples, amounts):
    """Move each sample's obstacle straight toward the point by amounts[n] (<= its distance).

    The direction is from the obstacle's closest point (box clamp, closed form) to the point, so
    the distance drops by exactly the amount moved.
    """
    moved = samples.copy()
    for n, amount in enumerate(amounts):
        local = point - center - samples[n]
        closest = np.clip(local, -SIZE / 2, SIZE / 2)
        gap = np.linalg.norm(local - closest)
        if gap > 0.0:
            moved[n] += min(amount, gap) * (local - closest) / gap
    return moved


def _cvar_of_mixture(point, center, atoms, masses, alpha):
    losses = D_MIN - box_point_distance(point - atoms, SIZE, center)
    return empirical_cvar(losses, alpha, masses)


def _scenario(rng, n, spread=0.3):
    point = np.array([1.2, 0.3, 0.1])
    center = np.array([0.1, 0.0, 0.05])
    return point, center, rng.normal(scale=spread, size=(n, 3))


def test_free_support_value_is_the_minimum_over_lambda_of_its_dual() -> None:
    """Support R^3: value = min over lam in [0, 1] of lam theta / alpha + CVaR(d_min - lam d_n)
    (the dual the LP solves), here minimised on a fine grid with the CVaR by its definition."""
    rng = np.random.default_rng(7)
    lams = np.linspace(0.0, 1.0, 2001)
    for _ in range(40):
        n = int(rng.integers(1, 8))
        samples = rng.normal(scale=rng.uniform(0.05, 0.8), size=(n, 3))
        weights = rng.dirichlet(np.ones(n))
        alpha = float(rng.uniform(0.05, 1.0))
        theta = float(rng.choice([0.0, rng.uniform(1e-3, 0.5)]))
        point = rng.normal(scale=1.5, size=3)
        d = D_MIN - collision_losses(point, SHAPE, np.zeros(3), samples, D_MIN)
        dual = [
            lam * theta / alpha + _cvar_by_definition(D_MIN - lam * d, alpha, weights)
            for lam in lams
        ]
        value = worst_case_cvar(point, SHAPE, np.zeros(3), samples, alpha, theta, D_MIN, weights)
        slope = theta / alpha + np.abs(d).max() / alpha  # the dual's Lipschitz bound in lam
        assert min(dual) - slope * (lams[1] - lams[0]) - 1e-9 <= value <= min(dual) + 1e-9


def test_theta_zero_equals_empirical_cvar() -> None:
    rng = np.random.default_rng(3)
    for alpha in (0.05, 0.2, 0.5, 1.0):
        point, center, samples = _scenario(rng, 10)
        weights = rng.dirichlet(np.ones(10))
        losses = D_MIN - box_point_distance(point - samples, SIZE, center)
        expected = empirical_cvar(losses, alpha, weights)
        value = worst_case_cvar(point, SHAPE, center, samples, alpha, 0.0, D_MIN, weights)
        np.testing.assert_allclose(value, expected, atol=1e-8)
        support = box([3.0, 3.0, 3.0])
        value = worst_case_cvar(point, SHAPE, center, samples, alpha, 0.0, D_MIN, weights, support)
        np.testing.assert_allclose(value, expected, atol=1e-7)


def test_monotone_in_theta_and_alpha() -> None:
    rng = np.random.default_rng(4)
    point, center, samples = _scenario(rng, 10)
    thetas = [0.0, 1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.5]
    alphas = [0.05, 0.1, 0.3, 0.6, 1.0]
    table = np.array(
        [
            [worst_case_cvar(point, SHAPE, center, samples, a, t, D_MIN) for t in thetas]
            for a in alphas
        ]
    )
    assert np.all(np.diff(table, axis=1) >= -1e-10)
    assert np.all(np.diff(table, axis=0) <= 1e-10)
    assert np.all(table[:, 1] > table[:, 0])  # a small radius already adds robustness
    np.testing.assert_allclose(table[:, -1].max(), D_MIN, atol=1e-9)  # capped at d_min


def test_upper_bounds_constructed_distributions_in_the_ball() -> None:
    rng = np.random.default_rng(5)
    n = 8
    for _ in range(40):
        point, center, samples = _scenario(rng, n)
        weights = rng.dirichlet(np.ones(n))
        alpha, theta = rng.uniform(0.05, 1.0), rng.choice([1e-3, 1e-2, 0.1])
        value = worst_case_cvar(point, SHAPE, center, samples, alpha, theta, D_MIN, weights)
        # Split each atom: a fraction f_n moves by delta_n (straight or random direction).
        fraction = rng.random(n) * (rng.random(n) < 0.5)
        delta = rng.exponential(size=n)
        budget = np.sum(weights * fraction * delta)
        delta *= theta / budget if budget > 0 else 0.0
        if rng.random() < 0.5:
            moved = _straight_moves(point, center, samples, delta)
        else:
            direction = rng.normal(size=(n, 3))
            moved = (
                samples + delta[:, None] * direction / np.linalg.norm(direction, axis=1)[:, None]
            )
        atoms = np.vstack([samples, moved])
        masses = np.concatenate([weights * (1 - fraction), weights * fraction])
        assert _cvar_of_mixture(point, center, atoms, masses, alpha) <= value + 1e-9


def test_single_sample_value_is_attained() -> None:
    point, center = np.array([1.2, 0.3, 0.1]), np.zeros(3)
    sample = np.array([[0.1, -0.05, 0.0]])
    gap = box_point_distance(point - sample[0], SIZE, center)
    for alpha, theta in [(0.1, 1e-3), (0.1, 0.05), (0.5, 0.2), (0.2, 1.0), (1.0, 0.3)]:
        value = worst_case_cvar(point, SHAPE, center, sample, alpha, theta, D_MIN)
        # Worst case: mass alpha moves theta/alpha toward the point (or all the way there).
        moved = _straight_moves(point, center, sample, [theta / alpha])
        built = _cvar_of_mixture(
            point, center, np.vstack([sample, moved]), np.array([1 - alpha, alpha]), alpha
        )
        np.testing.assert_allclose(value, built, atol=1e-6)
        np.testing.assert_allclose(value, min(D_MIN, D_MIN - gap + theta / alpha), atol=1e-9)


def test_far_samples_value_is_attained_by_shifting_the_tail() -> None:
    rng = np.random.default_rng(6)
    point, center = np.array([4.0, 1.0, 0.5]), np.zeros(3)
    samples = rng.normal(scale=0.3, size=(10, 3))
    weights = rng.dirichlet(np.ones(10))
    alpha, theta = 0.25, 0.02
    value = worst_case_cvar(point, SHAPE, center, samples, alpha, theta, D_MIN, weights)
    losses = D_MIN - box_point_distance(point - samples, SIZE, center)
    # Move exactly the worst alpha of mass (splitting the quantile atom) by theta / alpha.
    order = np.argsort(-losses)
    before = np.concatenate([[0.0], np.cumsum(weights[order])[:-1]])
    tail = np.zeros(10)
    tail[order] = np.clip(alpha - before, 0.0, weights[order])
    moved = _straight_moves(point, center, samples, np.full(10, theta / alpha))
    atoms = np.vstack([samples, moved])
    masses = np.concatenate([weights - tail, tail])
    np.testing.assert_allclose(np.sum(tail * theta / alpha), theta)  # the whole budget
    built = _cvar_of_mixture(point, center, atoms, masses, alpha)
    np.testing.assert_allclose(value, built, atol=1e-6)
    np.testing.assert_allclose(value, empirical_cvar(losses, alpha, weights) + theta / alpha)


def _dual_socp_value(point, shape, center, samples, weights, alpha, theta, support):
    """Joint SOCP from dualising psi_n (paper eq. drcvar_final with per-sample lambda, eta).

    psi_n(lam) = max u^T q - b^T mu - v^T w_n - h^T eta over ||u|| <= 1, ||v|| <= lam,
    u = A^T mu, v = u - C^T eta, mu, eta >= 0, so s_n >= d_min + t - (that objective).
    """
    A, b, C, h = shape.A, shape.b, support.A, support.b
    q = point - center
    n, m, k = len(samples), len(b), len(h)
    n_var = 2 + n + n * (m + k)  # t, lam, s, then (mu_n, eta_n) per sample
    cost = np.zeros(n_var)
    cost[0], cost[1], cost[2 : 2 + n] = -alpha, theta, weights
    rows_nonneg, rhs_nonneg, soc_rows, soc_rhs = [], [], [], []
    for j in range(n):
        mu = slice(2 + n + j * (m + k), 2 + n + j * (m + k) + m)
        eta = slice(mu.stop, mu.stop + k)
        # d_min + t - s_n - (q^T A^T mu - b^T mu - (A^T mu - C^T eta)^T w_n - h^T eta) <= 0
        row = np.zeros(n_var)
        row[0], row[2 + j] = 1.0, -1.0
        row[mu] = -(A @ q - b - A @ samples[j])
        row[eta] = -(C @ samples[j] - h)
        rows_nonneg.append(row)
        rhs_nonneg.append(-D_MIN)
        for idx in [2 + j, *range(mu.start, eta.stop)]:  # s_n, mu, eta >= 0
            row = np.zeros(n_var)
            row[idx] = -1.0
            rows_nonneg.append(row)
            rhs_nonneg.append(0.0)
        # (1, A^T mu) and (lam, A^T mu - C^T eta) in second-order cones.
        block = np.zeros((4, n_var))
        block[1:, mu] = -A.T
        soc_rows.append(block)
        soc_rhs.append([1.0, 0.0, 0.0, 0.0])
        block = np.zeros((4, n_var))
        block[0, 1] = -1.0
        block[1:, mu] = -A.T
        block[1:, eta] = C.T
        soc_rows.append(block)
        soc_rhs.append([0.0] * 4)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(
        sp.csc_matrix((n_var, n_var)),
        cost,
        sp.csc_matrix(np.vstack([np.array(rows_nonneg), *soc_rows])),
        np.concatenate([rhs_nonneg, np.concatenate(soc_rhs)]),
        [clarabel.NonnegativeConeT(len(rhs_nonneg))] + [clarabel.SecondOrderConeT(4)] * (2 * n),
        settings,
    )
    solution = solver.solve()
    assert str(solution.status) in ("Solved", "AlmostSolved")
    return solution.obj_val / alpha


def test_polyhedral_support_matches_dual_socp_and_is_below_free_value() -> None:
    rng = np.random.default_rng(7)
    for support in (box([0.6, 0.6, 0.6]), box([1.0, 0.4, 0.5], yaw=0.4), _octahedron(0.5)):
        point, center, samples = _scenario(rng, 200, spread=0.15)
        samples = samples[support.contains(samples)][:6]  # rejection sampling inside Omega
        weights = rng.dirichlet(np.ones(6))
        for alpha, theta in [(0.1, 1e-3), (0.2, 0.05), (0.5, 0.3)]:
            args = (point, SHAPE, center, samples, alpha, theta, D_MIN, weights)
            value = worst_case_cvar(*args, support=support)
            expected = _dual_socp_value(
                point, SHAPE, center, samples, weights, alpha, theta, support
            )
            np.testing.assert_allclose(value, expected, atol=1e-6)
            assert value <= worst_case_cvar(*args) + 1e-8


def _octahedron(radius: float) -> Polytope:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return Polytope(signs / np.sqrt(3.0), np.full(8, radius / np.sqrt(3.0)))


def test_huge_support_equals_free_value() -> None:
    rng = np.random.default_rng(8)
    point, center, samples = _scenario(rng, 10)
    for alpha, theta in [(0.1, 1e-3), (0.3, 0.05), (0.05, 0.5)]:
        args = (point, SHAPE, center, samples, alpha, theta, D_MIN)
        np.testing.assert_allclose(
            worst_case_cvar(*args, support=box([1e3, 1e3, 1e3])), worst_case_cvar(*args), atol=1e-7
        )


def test_polyhedral_support_caps_the_move_and_is_attained() -> None:
    # The point lies straight along +x from the box face; the support allows |w_x| <= a, so the
    # obstacle gets at most min(theta / alpha, a, gap) closer.
    point, center = np.array([1.0, 0.0, 0.0]), np.zeros(3)
    sample = np.zeros((1, 3))
    gap = 1.0 - SIZE[0] / 2
    for a, alpha, theta in [(0.3, 0.1, 1e-2), (0.3, 0.1, 0.2), (0.05, 0.5, 0.2), (2.0, 0.2, 1.0)]:
        support = box([2 * a, 2 * a, 2 * a])
        value = worst_case_cvar(point, SHAPE, center, sample, alpha, theta, D_MIN, support=support)
        shift = min(theta / alpha, a, gap)
        np.testing.assert_allclose(value, D_MIN - gap + shift, atol=1e-7)
        moved = np.array([[shift, 0.0, 0.0]])
        assert support.contains(moved[0], tol=1e-12)
        built = _cvar_of_mixture(
            point, center, np.vstack([sample, moved]), [1 - alpha, alpha], alpha
        )
        np.testing.assert_allclose(value, built, atol=1e-7)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": 1.5}, "alpha"),
        ({"alpha": np.nan}, "alpha"),
        ({"wasserstein_radius": -1e-3}, "wasserstein_radius"),
        ({"d_min": -0.1}, "d_min"),
        ({"weights": np.full(4, 0.3)}, "weights"),
        ({"weights": np.array([1.2, -0.2, 0.0, 0.0])}, "weights"),
        ({"weights": np.full(3, 1 / 3)}, "weights"),
        ({"samples": np.zeros((4, 2))}, "samples"),
        ({"samples": np.zeros((0, 3))}, "samples"),
        ({"point": np.zeros(2)}, "point"),
        ({"center": np.zeros(4)}, "center"),
        ({"support": box([0.1, 0.1, 0.1], center=[5.0, 0.0, 0.0])}, "support"),
        ({"shape": "box"}, "shape"),
    ],
)
def test_worst_case_cvar_bad_arguments(kwargs, name) -> None:
    args = {
        "point": np.array([1.0, 0.0, 0.0]),
        "shape": SHAPE,
        "center": np.zeros(3),
        "samples": np.zeros((4, 3)),
        "alpha": 0.1,
        "wasserstein_radius": 1e-3,
        "d_min": D_MIN,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        worst_case_cvar(**args)


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (([1.0, 2.0], 0.0), "alpha"),
        (([1.0, 2.0], 1.01), "alpha"),
        (([[1.0, 2.0]], 0.5), "losses"),
        (([1.0, np.inf], 0.5), "losses"),
        (([1.0, 2.0], 0.5, [0.5, 0.6]), "weights"),
        (([1.0, 2.0], 0.5, [0.5, 0.5, 0.0]), "weights"),
    ],
)
def test_empirical_cvar_bad_arguments(args, name) -> None:
    with pytest.raises(ValueError, match=name):
        empirical_cvar(*args)


def test_collision_losses_bad_d_min() -> None:
    with pytest.raises(ValueError, match="d_min"):
        collision_losses(np.ones(3), SHAPE, np.zeros(3), np.zeros((2, 3)), -1.0)
