"""Reference evaluators of the (worst-case) CVaR of the collision loss, independent of any MPC.

Conventions follow the paper: the loss of sample w is F = d_min - dist(z_i, O + z_j + w)
(eq. fdef), CVaR_{1-alpha}(X) = inf_z [alpha^{-1} E[(X + z)^+] - z] (eq. cvar) is the mean of
the worst alpha-fraction of X, and the safety constraint asks for a value <= 0 (eq. cvar_cons).
"""

from __future__ import annotations

from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog, minimize_scalar

from riskmpc.geometry import Polytope, point_distances
from riskmpc.geometry.inflated import capped_hull_support
from riskmpc.types import FloatArray

_WEIGHT_SUM_TOL = 1e-9
_SUPPORT_TOL = 1e-9
_LAMBDA_XATOL = 1e-10
_SOCP_TOL = 1e-11


def _check_alpha(alpha: float) -> float:
    if not np.isfinite(alpha) or not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must lie in (0, 1], got {alpha}")
    return float(alpha)


def _check_weights(weights: Any, n: int) -> FloatArray:
    """Probability weights of n atoms: uniform when None, else >= 0 and summing to 1."""
    if weights is None:
        return np.full(n, 1.0 / n)
    p = np.asarray(weights, dtype=np.float64)
    if p.shape != (n,):
        raise ValueError(f"weights must have shape ({n},), got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0.0):
        raise ValueError("weights must be finite and >= 0")
    if abs(p.sum() - 1.0) > _WEIGHT_SUM_TOL:
        raise ValueError(f"weights must sum to 1, got {p.sum()}")
    return p


def _check_vector(values: Any, name: str) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be a finite array of shape (3,), got shape {array.shape}")
    return array


def _check_samples(samples: Any) -> FloatArray:
    array = np.asarray(samples, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] < 1 or array.shape[1] != 3:
        raise ValueError(f"samples must have shape (n, 3) with n >= 1, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError("samples must contain only finite values")
    return array


def _check_nonnegative(value: float, name: str) -> float:
    if not np.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be finite and >= 0, got {value}")
    return float(value)


def empirical_cvar(losses: Any, alpha: float, weights: Any = None) -> float:
    """Exact CVaR_{1-alpha} of a discrete loss distribution (paper eq. cvar).

    The mean of the worst alpha of probability mass: atoms are taken from the largest loss
    down, and the atom at the alpha-quantile contributes only the mass still missing.

    Args:
        losses: Loss of each atom, shape (n,).
        alpha: Tail mass in (0, 1]; alpha = 1 gives the mean.
        weights: Probability of each atom, shape (n,), >= 0, summing to 1; uniform when None.

    Returns:
        CVaR_{1-alpha} in the units of the losses.
    """
    alpha = _check_alpha(alpha)
    x = np.asarray(losses, dtype=np.float64)
    if x.ndim != 1 or x.size < 1 or not np.all(np.isfinite(x)):
        raise ValueError(f"losses must be a finite array of shape (n,), n >= 1, got {x.shape}")
    p = _check_weights(weights, x.size)
    order = np.argsort(-x, kind="stable")
    x, p = x[order], p[order]
    mass_before = np.concatenate([[0.0], np.cumsum(p)[:-1]])
    # Mass of each atom that falls in the worst-alpha tail.
    tail = np.clip(alpha - mass_before, 0.0, p)
    return float(tail @ x / alpha)


def tail_mean(values: Any, weights: Any, alpha: float) -> FloatArray:
    """CVaR_{1-alpha} of weighted atoms along the last axis, vectorised over the leading ones.

    With values = n^T w_n this is the support function h_S(n) of the capped hull
    S_alpha = {sum p_n w_n : sum p_n = 1, 0 <= p_n <= pi_n / alpha} (docs/method.md): the
    largest mean of n^T w over a distribution that puts at most pi_n / alpha on atom n.

    Args:
        values: Atoms, (..., n).
        weights: Their probabilities pi_n, (..., n); each row >= 0 and summing to 1.
        alpha: Tail mass in (0, 1].

    Returns:
        The mean of the largest alpha of probability mass, (...).
    """
    return capped_hull_support(values, weights, _check_alpha(alpha))


def wasserstein1(
    samples_a: Any, samples_b: Any, weights_a: Any = None, weights_b: Any = None
) -> float:
    """Type-1 Wasserstein distance between two discrete distributions on R^3, m.

    The paper's ambiguity set is the ball of this distance around the N_s errors (Sec. III,
    with the Euclidean ground metric: the dual norm in ||A^T lambda|| <= lambda_theta). Solved
    exactly as the transport LP by POT's network simplex.

    Args:
        samples_a: Atoms of the first distribution, shape (n, 3), m.
        samples_b: Atoms of the second, shape (m, 3), m.
        weights_a: Probabilities of samples_a, (n,); uniform when None.
        weights_b: Probabilities of samples_b, (m,); uniform when None.
    """
    # Imported here: POT takes about a second to import, and every riskmpc process imports risk.
    import ot

    a, b = _check_samples(samples_a), _check_samples(samples_b)
    p, q = _check_weights(weights_a, len(a)), _check_weights(weights_b, len(b))
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    plan, log = ot.emd(p, q, cost, numItermax=1_000_000, log=True)
    if log["warning"] is not None:
        raise RuntimeError(f"the transport LP was not solved: {log['warning']}")
    return float(np.sum(plan * cost))


def collision_losses(
    point: Any, shape: Polytope, center: Any, samples: Any, d_min: float
) -> FloatArray:
    """Collision loss F(z_i, z_j, w_n) = d_min - dist(z_i, O + z_j + w_n) per sample (eq. fdef).

    Args:
        point: Controlled agent position z_i, shape (3,), m.
        shape: Neighbour shape O at the origin.
        center: Predicted neighbour position z_j, shape (3,), m.
        samples: Prediction-error samples w_n, shape (n, 3), m.
        d_min: Safety distance d_min >= 0, m.

    Returns:
        Losses, shape (n,), m; each <= d_min.
    """
    return _check_nonnegative(d_min, "d_min") - _sample_distances(point, shape, center, samples)


def _sample_distances(point: Any, shape: Polytope, center: Any, samples: Any) -> FloatArray:
    """d_n = dist(z_i, O + z_j + w_n) = dist(z_i - z_j - w_n, O), shape (n,), m."""
    if not isinstance(shape, Polytope):
        raise ValueError("shape must be a Polytope")
    relative = _check_vector(point, "point") - _check_vector(center, "center")
    return point_distances(relative - _check_samples(samples), shape)


def worst_case_cvar(
    point: Any,
    shape: Polytope,
    center: Any,
    samples: Any,
    alpha: float,
    wasserstein_radius: float,
    d_min: float,
    weights: Any = None,
    support: Polytope | None = None,
) -> float:
    """Worst-case CVaR of the collision loss over a type-1 Wasserstein ball (paper eq. cvar_cons).

    Computes inf_t sup_P E_P[(F + t)^+ - t alpha] / alpha over all P within W1 distance theta
    (Euclidean ground metric) of the weighted empirical distribution of the samples, supported
    on `support` (R^3 when None). Sion's theorem makes this equal to sup_P CVaR^P[F]; theta = 0
    gives `empirical_cvar(collision_losses(...))`. By W-DRO duality,

        alpha * value = inf_{t, lam >= 0} lam theta - t alpha
                        + sum_n p_n sup_{w in Omega} [(F(w) + t)^+ - lam ||w - w_n||].

    With psi_n(lam) = min_{w in Omega, r in O} ||z_i - z_j - w - r|| + lam ||w - w_n||, the inner
    sup is max(0, d_min + t - psi_n(lam)) because w = w_n is feasible. Since dist is 1-Lipschitz
    in w, psi_n(lam) = d_n for lam >= 1, so lam > 1 only adds lam theta and lam lies in [0, 1].

    * Omega = R^3: moving the obstacle straight toward z_i gives psi_n(lam) = lam d_n, so
      value = LP in (t, lam, s): min lam theta - t alpha + sum p_n s_n s.t. s_n >= 0,
      s_n >= F_n + t, s_n >= d_min + t - lam d_n, solved by HiGHS.
    * Omega = {w : C w <= h}: psi_n is a small SOCP (Clarabel), concave in lam. For fixed lam the
      min over t is piecewise linear with optimum at a breakpoint and equals alpha CVaR of the
      atoms d_min - psi_n(lam); the remaining 1-D convex problem in lam is solved by bounded
      Brent search (plus both end points).

    Args:
        point: Controlled agent position z_i, shape (3,), m.
        shape: Neighbour shape O at the origin.
        center: Predicted neighbour position z_j, shape (3,), m.
        samples: Prediction-error samples w_n, shape (n, 3), m.
        alpha: CVaR level in (0, 1].
        wasserstein_radius: Ball radius theta >= 0, m.
        d_min: Safety distance d_min >= 0, m.
        weights: Empirical probabilities p_n, shape (n,), >= 0, summing to 1; uniform if None.
        support: Polytope Omega of admissible errors containing every sample; R^3 when None.

    Returns:
        The worst-case CVaR_{1-alpha}[F], m; the constraint requires it to be <= 0.
    """
    alpha = _check_alpha(alpha)
    theta = _check_nonnegative(wasserstein_radius, "wasserstein_radius")
    d_min = _check_nonnegative(d_min, "d_min")
    w = _check_samples(samples)
    p = _check_weights(weights, w.shape[0])
    distances = _sample_distances(point, shape, center, w)
    if support is None:
        return _worst_case_free(distances, p, alpha, theta, d_min)
    if not isinstance(support, Polytope):
        raise ValueError("support must be a Polytope or None")
    if not np.all(support.contains(w, tol=_SUPPORT_TOL)):
        raise ValueError("samples must all lie in support")
    relative = _check_vector(point, "point") - _check_vector(center, "center")
    return _worst_case_polyhedral(relative, shape, support, w, p, alpha, theta, d_min)


def _worst_case_free(
    distances: FloatArray, p: FloatArray, alpha: float, theta: float, d_min: float
) -> float:
    """LP of the R^3-support case over x = (t, lam, s_1..s_n); see `worst_case_cvar`."""
    n = distances.size
    losses = d_min - distances
    eye = np.eye(n)
    ones = np.ones((n, 1))
    A_ub = np.block(
        [
            [ones, np.zeros((n, 1)), -eye],  # F_n + t - s_n <= 0
            [ones, -distances[:, None], -eye],  # d_min + t - lam d_n - s_n <= 0
        ]
    )
    b_ub = np.concatenate([-losses, np.full(n, -d_min)])
    cost = np.concatenate([[-alpha, theta], p])
    bounds = [(None, None), (0.0, 1.0)] + [(0.0, None)] * n
    result = linprog(cost, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs-ds")
    if result.status != 0:
        raise RuntimeError(f"HiGHS failed on the worst-case CVaR LP: {result.message}")
    lam = float(result.x[1])
    # Re-evaluate the objective exactly at the LP's lam (for lam <= 1 the atoms are
    # d_min - psi_n(lam) = d_min - lam d_n), free of the LP's feasibility tolerance.
    return lam * theta / alpha + empirical_cvar(d_min - lam * distances, alpha, p)


def _worst_case_polyhedral(
    relative: FloatArray,
    shape: Polytope,
    support: Polytope,
    w: FloatArray,
    p: FloatArray,
    alpha: float,
    theta: float,
    d_min: float,
) -> float:
    """1-D convex minimisation over lam in [0, 1] of lam theta / alpha + CVaR(d_min - psi(lam))."""
    psi = _PsiSolver(relative, shape, support)

    def objective(lam: float) -> float:
        psis = np.array([psi(w_n, lam) for w_n in w])
        return lam * theta / alpha + empirical_cvar(d_min - psis, alpha, p)

    search = minimize_scalar(
        objective, bounds=(0.0, 1.0), method="bounded", options={"xatol": _LAMBDA_XATOL}
    )
    return float(min(search.fun, objective(0.0), objective(1.0)))


class _PsiSolver:
    """psi_n(lam) = min_{w in Omega, r in O} ||relative - w - r|| + lam ||w - w_n||, m.

    SOCP in x = (w, r, u, v): min u + lam v s.t. ||relative - w - r|| <= u, ||w - w_n|| <= v,
    C w <= h, A r <= b. One Clarabel solver is built per evaluation of `worst_case_cvar`; only
    the cost (lam) and the right-hand side (w_n) change between calls.
    """

    def __init__(self, relative: FloatArray, shape: Polytope, support: Polytope) -> None:
        m, k = shape.n_faces, support.n_faces
        A = np.zeros((k + m + 8, 8))
        A[:k, 0:3] = support.A
        A[k : k + m, 3:6] = shape.A
        A[k + m, 6] = -1.0  # u
        A[k + m + 1 : k + m + 4, 0:3] = np.eye(3)  # relative - w - r
        A[k + m + 1 : k + m + 4, 3:6] = np.eye(3)
        A[k + m + 4, 7] = -1.0  # v
        A[k + m + 5 :, 0:3] = -np.eye(3)  # w - w_n
        self._b_fixed = np.concatenate([support.b, shape.b, [0.0], relative, [0.0]])
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = _SOCP_TOL
        settings.tol_gap_rel = _SOCP_TOL
        settings.tol_feas = _SOCP_TOL
        settings.presolve_enable = False  # required for data updates
        self._solver = clarabel.DefaultSolver(
            sp.csc_matrix((8, 8)),
            self._cost(0.0),
            sp.csc_matrix(A),
            self._rhs(np.zeros(3)),
            [
                clarabel.NonnegativeConeT(k + m),
                clarabel.SecondOrderConeT(4),
                clarabel.SecondOrderConeT(4),
            ],
            settings,
        )

    @staticmethod
    def _cost(lam: float) -> FloatArray:
        return np.array([0.0] * 6 + [1.0, lam])

    def _rhs(self, w_n: FloatArray) -> FloatArray:
        return np.concatenate([self._b_fixed, -w_n])

    def __call__(self, w_n: FloatArray, lam: float) -> float:
        self._solver.update(q=self._cost(lam), b=self._rhs(w_n))
        solution = self._solver.solve()
        if str(solution.status) not in ("Solved", "AlmostSolved"):
            raise RuntimeError(f"Clarabel failed on the support SOCP: {solution.status}")
        return float(solution.obj_val)
