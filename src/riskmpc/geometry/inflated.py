"""The inflated shape K = O ⊕ S of the exact DR-CVaR constraint, and distances to it.

For support R^3 and one dual vector shared by the samples, the paper's eq. drcvar_final holds
for neighbour j at step l iff

    dist(z_i - z_j, O ⊕ S_alpha) >= d_min + theta / alpha,
    S_alpha = { sum_n p_n w_n : sum_n p_n = 1, 0 <= p_n <= pi_n / alpha },

with pi_n the samples' empirical weights (docs/method.md, "The collision constraint as
geometry"). S is a "capped hull" of the samples: with caps >= 1 it is their convex hull.
Support functions: h_K(n) = h_O(n) + h_S(n), and h_S(n) = CVaR_alpha(n^T w) (`riskmpc.risk`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from ctypes import c_int
from dataclasses import dataclass
from typing import Any, cast

import daqp
import numpy as np

from riskmpc.geometry.polytope import Polytope
from riskmpc.types import FloatArray

__all__ = [
    "BoxFrame",
    "InflatedDistance",
    "InflatedProjection",
    "box_frame",
    "box_normals",
    "capped_hull_support",
    "inflated_distance",
    "project_inflated",
]

_TOLERANCE = 1e-10
_DAQP_OPTIMAL = 1
# DAQP's proximal-point iterations for the projection's singular Hessian (rank 3): a positive
# eps_prox forces them, and the iterates converge to the exact (unregularised) minimiser.
_EPS_PROX = 1e-8
_EQUALITY = 5  # DAQP's sense flag of an equality row
# Relative tolerance for recognising a centred box among H-representations.
_BOX_TOL = 1e-9
# Called with every query of `inflated_distance` while a `riskmpc.geometry.corpus.recording`
# block runs (it collects the queries a run asks for); None otherwise.
RECORDER: Callable[..., None] | None = None
_AXES = np.eye(3)  # row k: the unit vector along body axis k


def capped_hull_support(values: Any, weights: Any, alpha: float) -> FloatArray:
    """h_S(n) of S_alpha from the atoms' projections values = n^T w_n, vectorised over (..., n).

    The largest sum p_n values_n over 1^T p = 1, 0 <= p <= pi_n / alpha: fill the caps of the
    largest values first. This is CVaR_alpha of the weighted atoms (`riskmpc.risk.tail_mean`).

    Args:
        values: Atoms, (..., n).
        weights: Their probabilities pi_n, (..., n); each row >= 0 and summing to 1.
        alpha: Tail mass in (0, 1].
    """
    x = np.asarray(values, dtype=np.float64)
    p = np.asarray(weights, dtype=np.float64)
    if p.shape != x.shape:
        p = np.broadcast_to(p, x.shape)
    # Sorted along the last axis by flat indices into 2-D views (fewer passes than
    # take_along_axis, which this runs in every certificate).
    leading, n = x.shape[:-1], x.shape[-1]
    rows = x.reshape(-1, n)
    order = np.argsort(-rows, axis=-1, kind="stable") + n * np.arange(len(rows))[:, None]
    x, p = rows.ravel()[order], p.reshape(-1, n).ravel()[order]
    mass_before = np.cumsum(p, axis=-1) - p
    tail = np.minimum(np.maximum(alpha - mass_before, 0.0), p)  # np.clip, without its overhead
    return cast(FloatArray, ((tail * x).sum(axis=-1) / alpha).reshape(leading))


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
        return box_normals(points @ self.rotation, self.half) @ self.rotation.T


def box_normals(local: FloatArray, half: FloatArray) -> FloatArray:
    """Outward unit normals of the boxes |q| <= half through the closest points of `local`
    (body coordinates, (..., 3)); inside a box, the nearest face's normal."""
    excess = local - np.minimum(np.maximum(local, -half), half)
    norm = np.sqrt((excess * excess).sum(axis=-1, keepdims=True))
    outside = norm > 0
    if outside.all():  # the usual case: no point inside a box
        return cast(FloatArray, excess / norm)
    face = (half - np.abs(local)).argmin(axis=-1)
    inside = _AXES[face] * np.where(local >= 0, 1.0, -1.0)
    return np.where(outside, excess / np.where(outside, norm, 1.0), inside)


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


def _caps(samples: Any, caps: Any) -> tuple[FloatArray, FloatArray]:
    W = np.asarray(samples, float).reshape(-1, 3)
    caps = np.asarray(caps, float).reshape(-1)
    n = W.shape[0]
    if caps.shape != (n,) or np.any(caps < 0) or caps.sum() < 1 - 1e-12:
        raise ValueError(f"caps must be (n,) = ({n},), >= 0, summing to >= 1; got {caps}")
    return W, caps


def _solve_projection(
    r: FloatArray, M: FloatArray, A: FloatArray, lower: FloatArray, upper: FloatArray, n: int
) -> FloatArray | None:
    """min 1/2 ||r - M x||^2 over x = (o, p) with the simple bounds `lower`/`upper` of x, rows
    A x <= upper_rows (the shape), and 1^T p = 1 as the last row; None unless DAQP is optimal."""
    H = M.T @ M
    f = -M.T @ r
    simplex = np.zeros((1, M.shape[1]))
    simplex[0, M.shape[1] - n :] = 1.0
    rows = np.vstack([A, simplex])
    sense = np.zeros(upper.size + 1, dtype=c_int)
    sense[-1] = _EQUALITY
    x, _, flag, _ = daqp.solve(
        np.ascontiguousarray(H),
        np.ascontiguousarray(f),
        np.ascontiguousarray(rows),
        np.concatenate([upper, [1.0]]),
        np.concatenate([lower, [1.0]]),
        sense,
        eps_prox=_EPS_PROX,
    )
    x = np.asarray(x, float)
    if flag != _DAQP_OPTIMAL or not np.all(np.isfinite(x)):
        return None
    return x


def project_inflated(point: Any, shape: Polytope, samples: Any, caps: Any) -> InflatedProjection:
    """Project r onto O ⊕ S with S = {W^T p : 1^T p = 1, 0 <= p <= caps} (a DAQP QP).

    Solves min 1/2 ||r - o - W^T p||^2 s.t. A o <= b, 1^T p = 1, 0 <= p <= caps over (o, p):
    an exact computation of the distance the DR-CVaR constraint bounds, independent of the
    support-function algebra the controller uses.

    Args:
        point: Query point r = z_i - z_j, (3,) [m].
        shape: The neighbour's shape O at the origin.
        samples: Error samples w_n, (n, 3) [m].
        caps: Upper bounds pi_n / alpha on each p_n, (n,); they must sum to at least 1.

    Returns:
        The distance, the closest point, the unit normal and the weights p.

    Raises:
        RuntimeError: DAQP did not report an optimal solution.
    """
    r = np.asarray(point, float).reshape(3)
    W, caps = _caps(samples, caps)
    n, m = W.shape[0], shape.n_faces
    M = np.hstack([np.eye(3), W.T])
    # Simple bounds on x = (o, p) first (o is free: +-inf), then the rows A o <= b.
    lower = np.concatenate([np.full(3, -1e30), np.zeros(n), np.full(m, -1e30)])
    upper = np.concatenate([np.full(3, 1e30), caps, shape.b])
    A = np.hstack([shape.A, np.zeros((m, n))])
    x = _solve_projection(r, M, A, lower, upper, n)
    if x is None:
        raise RuntimeError("DAQP failed to project onto the inflated shape")
    closest = M @ x
    gap = r - closest
    distance = float(np.linalg.norm(gap))
    inside = distance <= _TOLERANCE
    normal = np.zeros(3) if inside else gap / distance
    return InflatedProjection(0.0 if inside else distance, closest, normal, np.clip(x[3:], 0, None))


@dataclass(frozen=True)
class InflatedDistance:
    """A certified lower bound of dist(r, K), K = O ⊕ S_alpha for a box O (see `inflated_distance`).

    Attributes:
        lower: n^T r - h_K(n) [m] for the unit normal n below: a lower bound of dist(r, K) for
            any n, equal to it at the normal through the closest point; negative inside K.
        normal: The normal used, (3,).
        solved: Whether the projection QP solved (else `lower` comes from the guess normal).
    """

    lower: float
    normal: FloatArray
    solved: bool


def inflated_distance(
    point: Any,
    frame: BoxFrame,
    samples: Any,
    weights: Any,
    alpha: float,
    guess_normal: Any,
) -> InflatedDistance:
    """dist(r, O ⊕ S_alpha) for a box O, as a bound that is sound whatever the solver does.

    The projection QP (DAQP, over the box in body coordinates and the capped simplex) gives the
    closest point c and the normal n = (r - c) / ||r - c||; the distance reported is then
    n^T r - h_O(n) - CVaR_alpha(n^T w) with the closed-form support functions, which bounds the
    distance from below for every unit n (weak duality) and equals it at the exact n. A QP that
    fails, or a point inside K, leaves the bound of `guess_normal`: conservative, never unsafe.

    Args:
        point: r = z_i - z_j, (3,) [m].
        frame: The box O at the origin.
        samples: Error samples w_n, (n, 3) [m].
        weights: Their weights pi_n, (n,), summing to 1; the caps are pi_n / alpha.
        alpha: CVaR level alpha in (0, 1].
        guess_normal: A unit normal to fall back on, (3,).
    """
    r = np.asarray(point, float).reshape(3)
    W = np.asarray(samples, float).reshape(-1, 3)
    weights = np.asarray(weights, float).reshape(-1)
    n = W.shape[0]

    def bound(normal: FloatArray) -> float:
        return float(
            normal @ r - frame.support(normal) - capped_hull_support(W @ normal, weights, alpha)
        )

    guess = np.asarray(guess_normal, float).reshape(3)
    if RECORDER is not None:
        RECORDER(r, frame, W, weights, alpha, guess)
    best = InflatedDistance(bound(guess), guess, False)
    caps = weights / alpha
    if caps.sum() <= 1.0 + 1e-9:
        # alpha = 1: the caps fix p (S_1 is the weighted mean alone), so K is O shifted by it
        # and the closest point is the box's; the QP would have no freedom left in p, which
        # DAQP fails on about once in 5000 such cases with 30 samples.
        normal = frame.outward_directions(r - W.T @ (caps / caps.sum()))
        closed = InflatedDistance(bound(normal), normal, True)
        return closed if closed.lower >= best.lower else dataclasses.replace(best, solved=True)
    M = np.hstack([frame.rotation, W.T])
    lower = np.concatenate([-frame.half, np.zeros(n)])
    upper = np.concatenate([frame.half, caps])
    x = _solve_projection(r, M, np.zeros((0, 3 + n)), lower, upper, n)
    if x is None:
        return best
    gap = r - M @ x
    distance = float(np.linalg.norm(gap))
    if distance <= _TOLERANCE:
        return InflatedDistance(best.lower, best.normal, True)
    normal = gap / distance
    exact = bound(normal)
    # Inside K (a distance at the solver's accuracy) the guess may bound it better.
    return (
        InflatedDistance(exact, normal, True)
        if exact >= best.lower
        else dataclasses.replace(best, solved=True)
    )
