"""A sufficient condition of the collision constraints, cheap enough to check every plan.

The check: the loss l(w) = d_min - dist(z_i, O_j + z_j + w) is 1-Lipschitz in the error w, so
over the type-1 Wasserstein ball of radius theta around the samples (Euclidean ground metric)

    sup_P CVaR_{1-alpha}^P[l] <= CVaR_emp[l] + theta / alpha <= max_n l(w_hat_n) + theta / alpha

(Kantorovich-Rubinstein bound on E[(l - t)^+] inside the CVaR's infimum over t). Hence
dist(z_i, O_j + z_j + w_hat_n) >= d_min + theta / alpha for every sample satisfies the paper's
eq. drcvar_final, with any support (a smaller support only shrinks the sup). The nominal error
w = 0 is checked too, which covers the deterministic constraint (theta = 0). Distances are
bounded below by the largest face distance max_k (a_k^T (z_i - z_j - w) - b_k) / ||a_k||,
exact off edges and corners and never larger than the true distance.
"""

from __future__ import annotations

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.types import FloatArray

__all__ = ["clearance"]


def clearance(
    positions: FloatArray,
    forecast: NeighbourForecast,
    theta: float,
    alpha: float,
    d_min: float,
) -> FloatArray:
    """Per horizon step, a lower bound of the slack of the sufficient condition above [m].

    Args:
        positions: The agent's positions z_i(k+l|k), l = 1..T, (T, 3) [m].
        forecast: The neighbour's predictions, shape and error samples.
        theta, alpha, d_min: As given to the constraints (theta = 0 for deterministic).

    Returns:
        (T,) values of min_w LB dist(z_i(l), O_j + z_j(l) + w) - d_min - theta_l / alpha over
        w in {0} and the samples with positive weight; all >= 0 means the constraint holds.
    """
    positions = np.asarray(positions, dtype=float)
    norms = np.linalg.norm(forecast.A, axis=1)

    def face_bound(rel: FloatArray) -> FloatArray:
        """Largest signed distance to a face plane, (..., 3) -> (...)."""
        bound: FloatArray = ((rel @ forecast.A.T - forecast.b) / norms).max(axis=-1)
        return bound

    nominal = face_bound(positions - forecast.centers)  # (T,)
    shifted = face_bound((positions - forecast.centers)[:, None, :] - forecast.samples)  # (T, N_s)
    worst = np.minimum(nominal, np.where(forecast.weights > 0, shifted, np.inf).min(axis=1))
    # The warm-up rule of `effective_samples`: a step without samples gets theta = 0.
    theta_l = np.where(forecast.weights.sum(axis=1) > 0, theta, 0.0)
    slack: FloatArray = worst - d_min - theta_l / alpha
    return slack
