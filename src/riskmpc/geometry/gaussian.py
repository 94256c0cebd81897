"""The chance constraint's shape: a box grown by a confidence ellipsoid of Gaussian errors.

The chance-constrained baseline (Zhu & Alonso-Mora, "Chance-constrained collision avoidance for
MAVs in dynamic environments", RA-L 2019) models the prediction error w of a neighbour as
Gaussian, w ~ N(mu, Sigma), and asks P(collision) <= alpha. Its linearised form, for a unit
normal n: n^T (z_i - z_j) >= h_O(n) + d_min + n^T mu + Phi^-1(1 - alpha) sqrt(n^T Sigma n).
Since n^T w ~ N(n^T mu, n^T Sigma n), one such n makes P(n^T (z_i - z_j - w) < h_O(n) + d_min)
= alpha at equality: with probability at least 1 - alpha the neighbour's box stays beyond the
plane, d_min away, so this is a sufficient condition (sound; conservative where the plane is
not the tightest).

The right-hand side is n^T mu plus the support function of E = {mu + L u : ||u|| <= 1} with
L = Phi^-1(1 - alpha) Sigma^(1/2), so the constraint holds for some n exactly when
dist(z_i - z_j, O ⊕ E) >= d_min: the same geometry as DR-CVaR with S_alpha replaced by E.
`ellipsoid_root` gives L from weighted samples; `gaussian_distance` the exact distance by a
second-order cone program (Clarabel), reported as the bound at the normal it finds, which is a
lower bound of the distance whatever the solver does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import clarabel
import numpy as np
import scipy.sparse as sp
from scipy.special import ndtri

from riskmpc.geometry.inflated import BoxFrame
from riskmpc.types import FloatArray

__all__ = ["GaussianDistance", "ellipsoid_root", "gaussian_distance", "gaussian_moments"]

_ACCEPTED = ("Solved", "AlmostSolved")
_TOLERANCE = 1e-9  # [m] a distance below this counts as contact


def gaussian_moments(samples: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Weighted mean mu (..., 3) and covariance Sigma (..., 3, 3) of error samples (..., n, 3)
    with weights (..., n) that sum to 1 (the maximum-likelihood fit, no Bessel correction)."""
    mean = np.einsum("...n,...nk->...k", weights, samples)
    centred = samples - mean[..., None, :]
    cov = np.einsum("...n,...nk,...nm->...km", weights, centred, centred)
    return mean, cov


def ellipsoid_root(cov: FloatArray, alpha: float) -> FloatArray:
    """L = Phi^-1(1 - alpha) Sigma^(1/2), symmetric, (..., 3, 3): h_E(n) - n^T mu = ||L n||."""
    values, vectors = np.linalg.eigh(cov)
    scale = ndtri(1.0 - alpha) * np.sqrt(np.clip(values, 0.0, None))
    return cast(FloatArray, np.einsum("...km,...m,...lm->...kl", vectors, scale, vectors))


@dataclass(frozen=True)
class GaussianDistance:
    """A lower bound of dist(r, O ⊕ E) [m], the normal it is taken at, and whether the cone
    program solved (else the bound is the guess normal's)."""

    lower: float
    normal: FloatArray
    solved: bool


def gaussian_distance(
    point: Any, frame: BoxFrame, mean: Any, root: Any, guess_normal: Any
) -> GaussianDistance:
    """dist(r, O ⊕ E) for a box O at the origin and E = {mean + root u : ||u|| <= 1}.

    The projection is min ||r - R s - mean - root u|| over |s| <= half, ||u|| <= 1 (Clarabel);
    the reported distance is n^T r - h_O(n) - n^T mean - ||root n|| at n = the unit gap, which
    is at most the distance for any unit n (weak duality) and equals it at the solution.

    Args:
        point: r = z_i - z_j, (3,) [m].
        frame: The box O.
        mean: The error mean mu, (3,) [m].
        root: `ellipsoid_root` of the covariance, (3, 3) [m].
        guess_normal: A unit normal to fall back on, (3,).
    """
    r, mu = np.asarray(point, float).reshape(3), np.asarray(mean, float).reshape(3)
    L = np.asarray(root, float).reshape(3, 3)

    def bound(normal: FloatArray) -> float:
        return float(normal @ (r - mu) - frame.support(normal) - np.linalg.norm(L @ normal))

    guess = np.asarray(guess_normal, float).reshape(3)
    best = GaussianDistance(bound(guess), guess, False)
    R, eye, zero = frame.rotation, np.eye(3), np.zeros((3, 3))
    # Variables (t, s, u); minimise t with (t, r - mu - R s - L u) and (1, u) in second-order
    # cones and -half <= s <= half.
    A = np.vstack(
        [
            np.hstack([[[-1.0]], np.zeros((1, 6))]),
            np.hstack([np.zeros((3, 1)), R, L]),
            np.zeros((1, 7)),
            np.hstack([np.zeros((3, 1)), zero, -eye]),
            np.hstack([np.zeros((3, 1)), eye, zero]),
            np.hstack([np.zeros((3, 1)), -eye, zero]),
        ]
    )
    b = np.concatenate([[0.0], r - mu, [1.0], np.zeros(3), frame.half, frame.half])
    cones = [
        clarabel.SecondOrderConeT(4),
        clarabel.SecondOrderConeT(4),
        clarabel.NonnegativeConeT(6),
    ]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # Tight: the bound at the solution's normal is only as good as that normal.
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    q = np.zeros(7)
    q[0] = 1.0
    try:
        solution = clarabel.DefaultSolver(
            sp.csc_matrix((7, 7)), q, sp.csc_matrix(A), b, cones, settings
        ).solve()
    except Exception:  # a solver failure leaves the guess's bound: conservative, never unsafe
        return best
    if str(solution.status) not in _ACCEPTED:
        return best
    x = np.asarray(solution.x)
    gap = r - mu - R @ x[1:4] - L @ x[4:7]
    distance = float(np.linalg.norm(gap))
    if distance <= _TOLERANCE:
        return GaussianDistance(best.lower, best.normal, True)
    normal = gap / distance
    exact = bound(normal)
    return (
        GaussianDistance(exact, normal, True)
        if exact >= best.lower
        else GaussianDistance(best.lower, best.normal, True)
    )
