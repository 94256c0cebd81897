"""Exact point-polytope and polytope-polytope distances from a conic solver (Clarabel).

These are the reference distances of paper eq. DistanceDefinition, used to evaluate the collision
loss F (eq. fdef) and to audit plans; the simulator uses the closed-form `box_point_distance`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sp

from riskmpc.geometry.polytope import Polytope, _points
from riskmpc.types import FloatArray

# Tight interior-point tolerances: distances are accurate to ~1e-10 m on unit-scale problems.
_TOLERANCE = 1e-11
_ACCEPTED = ("Solved", "AlmostSolved")
_CONTACT_TOL = 1e-10
_IDENTITY_3 = sp.identity(3, format="csc")
_ZERO_7 = sp.csc_matrix((7, 7))


@dataclass(frozen=True, eq=False)
class Projection:
    """Euclidean projection of a point p onto O = {r : A r <= b} with its dual certificate.

    Attributes:
        closest: argmin_{r in O} ||p - r||, shape (3,), m.
        distance: dist(p, O), m; 0 when p is in O.
        dual: lambda >= 0, shape (m,), certifying the distance through paper Proposition 1:
            ||A^T lambda||_2 = 1 and (A p - b)^T lambda = distance when distance > 0;
            all zeros when p is in O.
    """

    closest: FloatArray
    distance: float
    dual: FloatArray


def _settings() -> Any:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = _TOLERANCE
    settings.tol_gap_rel = _TOLERANCE
    settings.tol_feas = _TOLERANCE
    settings.tol_ktratio = 1e-9
    return settings


def _solve(
    P: sp.csc_matrix,
    q: FloatArray,
    A: FloatArray,
    b: FloatArray,
    cones: list[Any],
) -> Any:
    """Solve min 1/2 x^T P x + q^T x s.t. A x + s = b, s in cones, with a fresh Clarabel solver.

    A solver is never reused through `update`: a reused solver's answer depends, at round-off
    level, on the problems it solved before, and the nonconvex MPC amplifies that into runs
    whose outcome depended on the earlier runs in the same process.

    Raises:
        ValueError: If the problem is infeasible (an empty polytope).
        RuntimeError: If Clarabel fails for any other reason.
    """
    solver = clarabel.DefaultSolver(P, q, sp.csc_matrix(A), b, cones, _settings())
    solution = solver.solve()
    status = str(solution.status)
    if status.endswith("Infeasible"):
        raise ValueError(f"the polytope(s) must be non-empty (solver status {status})")
    if status not in _ACCEPTED:
        raise RuntimeError(f"Clarabel failed on a distance problem: {status}")
    return solution


def project_point(point: Any, poly: Polytope) -> Projection:
    """Project a point onto a polytope: min 1/2 ||p - r||^2 s.t. A r <= b.

    The KKT conditions give A^T mu = p - r for the multipliers mu >= 0 and mu^T (A r - b) = 0,
    so lambda = mu / ||A^T mu|| (= mu / distance) satisfies ||A^T lambda|| = 1 and
    (A p - b)^T lambda = ||p - r||^2 / distance = distance (paper Proposition 1).

    Args:
        point: Query point p, shape (3,), m.
        poly: The polytope O.

    Returns:
        The projection, distance and dual certificate.
    """
    pts, single = _points(point, "point")
    if not single:
        raise ValueError(f"point must have shape (3,), got {np.shape(point)}")
    p = pts[0]
    m = poly.n_faces
    if np.all(poly.A @ p <= poly.b):
        return Projection(closest=p.copy(), distance=0.0, dual=np.zeros(m))
    solution = _solve(
        _IDENTITY_3,
        -p,
        poly.A,
        poly.b,
        [clarabel.NonnegativeConeT(m)],
    )
    closest = np.array(solution.x)
    mu = np.maximum(np.array(solution.z), 0.0)
    distance = float(np.linalg.norm(p - closest))
    scale = float(np.linalg.norm(poly.A.T @ mu))
    # Normalising by ||A^T mu|| rather than by the distance keeps ||A^T lambda|| = 1 to rounding
    # even when the point is a hair outside and both are tiny.
    dual = mu / scale if scale > 0.0 else np.zeros(m)
    return Projection(closest=closest, distance=distance, dual=dual)


def point_distance(point: Any, poly: Polytope) -> float:
    """Distance dist(p, O) from one point, shape (3,), to a polytope, m (0 inside)."""
    return project_point(point, poly).distance


def point_distances(points: Any, poly: Polytope) -> FloatArray:
    """Distances from each of `points`, shape (n, 3), to a polytope, shape (n,), m (0 inside)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {pts.shape}")
    return np.array([point_distance(p, poly) for p in pts], dtype=np.float64)


def polytope_distance(P: Polytope, Q: Polytope) -> float:
    """Distance min ||x - y|| s.t. x in P, y in Q between two polytopes, m (0 if they meet).

    Solved as the SOCP min tau s.t. ||x - y|| <= tau: its objective is the distance itself, so
    the solver tolerance bounds the distance error directly, also when it is zero. Distances
    below 1e-10 m (the solver accuracy) are returned as exactly 0.
    """
    if not isinstance(P, Polytope) or not isinstance(Q, Polytope):
        raise ValueError("P and Q must both be Polytope instances")
    m, k = P.n_faces, Q.n_faces
    # Variables (x, y, tau); rows: A_P x <= b_P, A_Q y <= b_Q, (tau, x - y) in the 4-D cone.
    A = np.zeros((m + k + 4, 7))
    A[:m, 0:3] = P.A
    A[m : m + k, 3:6] = Q.A
    A[m + k, 6] = -1.0
    A[m + k + 1 :, 0:3] = -np.eye(3)
    A[m + k + 1 :, 3:6] = np.eye(3)
    b = np.concatenate([P.b, Q.b, np.zeros(4)])
    cost = np.zeros(7)
    cost[6] = 1.0
    solution = _solve(
        _ZERO_7,
        cost,
        A,
        b,
        [clarabel.NonnegativeConeT(m + k), clarabel.SecondOrderConeT(4)],
    )
    distance = float(solution.obj_val)
    # Below the solver accuracy the polytopes touch or overlap; report an exact 0 so callers
    # can test contact with `<= 0`.
    return distance if distance > _CONTACT_TOL else 0.0
