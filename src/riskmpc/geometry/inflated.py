"""The inflated shape K = O ⊕ S of the exact DR-CVaR constraint, and distances to it.

For support R^3 and one dual vector shared by the samples, the paper's eq. drcvar_final holds
for neighbour j at step l iff

    dist(z_i - z_j, O ⊕ S_alpha) >= d_min + theta / alpha,
    S_alpha = { sum_n p_n w_n : sum_n p_n = 1, 0 <= p_n <= pi_n / alpha },

with pi_n the samples' empirical weights (shared DESIGN.md, "The collision constraint as
geometry"). S is a "capped hull" of the samples: with caps >= 1 it is their convex hull.
Support functions: h_K(n) = h_O(n) + h_S(n), and h_S(n) = CVaR_alpha(n^T w) (`riskmpc.risk`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sp

from riskmpc.geometry.polytope import Polytope
from riskmpc.types import FloatArray

__all__ = ["BoxFrame", "InflatedProjection", "box_frame", "project_inflated"]

_TOLERANCE = 1e-10
_ACCEPTED = ("Solved", "AlmostSolved")
# Relative tolerance for recognising a centred box among H-representations.
_BOX_TOL = 1e-9


@dataclass(frozen=True)
class BoxFrame:
    """A box centred at the origin: O = {R q : |q| <= half}.

    Attributes:
        rotation: Body-to-world rotation R, (3, 3); its columns are the face normals.
        half: Half side lengths [m], (3,).
    """

    rotation: FloatArray
    half: FloatArray

    def support(self, normals: FloatArray) -> FloatArray:
        """h_O(n) = sum_k half_k |R_k^T n| for normals (..., 3) -> (...) [m per unit of n]."""
        return np.abs(normals @ self.rotation) @ self.half

    def outward_directions(self, points: FloatArray) -> FloatArray:
        """Unit normals of the supporting planes through the closest points, (..., 3).

        Outside the box this is (p - proj(p)) / ||p - proj(p)||, the direction that makes
        n^T p - h_O(n) equal to dist(p, O); inside it is the normal of the nearest face.
        """
        local = points @ self.rotation
        excess = local - np.clip(local, -self.half, self.half)
        norm = np.linalg.norm(excess, axis=-1, keepdims=True)
        face = np.argmin(self.half - np.abs(local), axis=-1)
        inside = np.zeros_like(local)
        np.put_along_axis(inside, face[..., None], 1.0, axis=-1)
        inside *= np.where(local >= 0, 1.0, -1.0)
        direction = np.where(norm > 0, excess / np.where(norm > 0, norm, 1.0), inside)
        return direction @ self.rotation.T


def box_frame(A: Any, b: Any) -> BoxFrame | None:
    """The frame of a centred box given as {A p <= b} with rows (R^T; -R^T), b = (h; h), else None.

    This is the form `riskmpc.geometry.box` returns for a box at the origin; any other polytope
    (None) takes the general, slower path through its vertices.
    """
    A, b = np.asarray(A, float), np.asarray(b, float)
    if A.shape != (6, 3) or b.shape != (6,):
        return None
    R = A[:3].T
    scale = max(1.0, float(np.abs(b).max()))
    if (
        np.abs(A[3:] + A[:3]).max() > _BOX_TOL
        or np.abs(b[3:] - b[:3]).max() > _BOX_TOL * scale
        or np.abs(R.T @ R - np.eye(3)).max() > _BOX_TOL
        or np.any(b[:3] <= 0)
    ):
        return None
    return BoxFrame(R, b[:3].copy())


@dataclass(frozen=True)
class InflatedProjection:
    """Euclidean projection of a point r onto K = O ⊕ S.

    Attributes:
        distance: dist(r, K) [m]; 0 when r is in K.
        closest: The closest point of K, (3,) [m].
        normal: (r - closest) / distance, (3,); zeros when r is in K.
        weights: The sample weights p of the closest point's part in S, (n,).
    """

    distance: float
    closest: FloatArray
    normal: FloatArray
    weights: FloatArray


def project_inflated(point: Any, shape: Polytope, samples: Any, caps: Any) -> InflatedProjection:
    """Project r onto O ⊕ S with S = {W^T p : 1^T p = 1, 0 <= p <= caps} (Clarabel QP).

    Solves min 1/2 ||r - o - W^T p||^2 s.t. A o <= b, 1^T p = 1, 0 <= p <= caps over (o, p):
    an independent, exact computation of the distance the DR-CVaR constraint bounds.

    Args:
        point: Query point r = z_i - z_j, (3,) [m].
        shape: The neighbour's shape O at the origin.
        samples: Error samples w_n, (n, 3) [m].
        caps: Upper bounds pi_n / alpha on each p_n, (n,); they must sum to at least 1.

    Returns:
        The distance, the closest point, the unit normal and the weights p.
    """
    r = np.asarray(point, float).reshape(3)
    W = np.asarray(samples, float).reshape(-1, 3)
    caps = np.asarray(caps, float).reshape(-1)
    n = W.shape[0]
    if caps.shape != (n,) or np.any(caps < 0) or caps.sum() < 1 - 1e-12:
        raise ValueError(f"caps must be (n,) = ({n},), >= 0, summing to >= 1; got {caps}")
    m = shape.n_faces
    # x = (o, p); the objective 1/2 ||r - M x||^2 with M = [I, W^T].
    M = np.hstack([np.eye(3), W.T])
    P = sp.csc_matrix(np.triu(M.T @ M))
    q = -M.T @ r
    A = np.zeros((1 + m + 2 * n, 3 + n))
    A[0, 3:] = 1.0  # 1^T p = 1 (zero cone)
    A[1 : 1 + m, :3] = shape.A  # A o <= b
    A[1 + m : 1 + m + n, 3:] = -np.eye(n)  # -p <= 0
    A[1 + m + n :, 3:] = np.eye(n)  # p <= caps
    rhs = np.concatenate([[1.0], shape.b, np.zeros(n), caps])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = _TOLERANCE
    solver = clarabel.DefaultSolver(
        P,
        q,
        sp.csc_matrix(A),
        rhs,
        [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(m + 2 * n)],
        settings,
    )
    solution = solver.solve()
    if str(solution.status) not in _ACCEPTED:
        raise RuntimeError(f"Clarabel failed to project onto the inflated shape: {solution.status}")
    x = np.asarray(solution.x)
    closest = M @ x
    gap = r - closest
    distance = float(np.linalg.norm(gap))
    normal = gap / distance if distance > _TOLERANCE else np.zeros(3)
    return InflatedProjection(
        distance if distance > _TOLERANCE else 0.0, closest, normal, np.clip(x[3:], 0, None)
    )
