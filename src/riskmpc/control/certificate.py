"""The one certificate every applied plan passes: the exact DR-CVaR (or deterministic) constraint.

Per neighbour j and step l the paper's constraint (eq. drcvar_final, support R^3, shared dual)
is dist(z_i - z_j, K) >= margin with K = O_j ⊕ S_alpha and margin = d_min + theta / alpha
(`riskmpc.geometry.inflated`); the deterministic baseline is the same with K = O_j and
margin = d_min. For any unit n, n^T (z_i - z_j) - h_K(n) <= dist(z_i - z_j, K), with equality
at the normal through the closest point. So a plan is certified step by step by a half-space
with its own normal (cheap, vectorised), and only where that fails by the exact projection.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.geometry import Polytope, point_distance
from riskmpc.geometry.inflated import BoxFrame, box_frame, project_inflated
from riskmpc.risk import tail_mean
from riskmpc.types import FloatArray

__all__ = ["Certificate", "InflatedForecast", "certify"]


@dataclass(frozen=True)
class InflatedForecast:
    """One neighbour's inflated shapes K_l = O ⊕ S_alpha,l over the horizon l = 1..T.

    Attributes:
        centers: Predicted positions z_j(k+l|k) [m], (T, 3).
        shape: O_j at the origin.
        frame: O_j as a centred box (fast closed forms), or None for a general polytope.
        samples: Error samples after the warm-up rule [m], (T, N_s, 3).
        weights: Their weights pi_n, (T, N_s); rows sum to 1.
        alpha: CVaR level alpha.
        margin: d_min + theta_l / alpha per step [m], (T,).
        robust: False for the deterministic constraint (K = O_j, samples unused).
    """

    centers: FloatArray
    shape: Polytope
    frame: BoxFrame | None
    samples: FloatArray
    weights: FloatArray
    alpha: float
    margin: FloatArray
    robust: bool

    @classmethod
    def from_forecast(
        cls, forecast: NeighbourForecast, theta: float, alpha: float, d_min: float, robust: bool
    ) -> InflatedForecast:
        """Apply the warm-up rule (no samples yet: one zero sample, theta = 0) to a forecast."""
        has = forecast.weights.sum(axis=1) > 0
        weights = np.where(has[:, None], forecast.weights, 0.0)
        weights[~has, 0] = 1.0
        samples = np.where(has[:, None, None], forecast.samples, 0.0)
        theta_l = np.where(has, theta, 0.0) if robust else np.zeros(len(has))
        return cls(
            np.asarray(forecast.centers, float),
            Polytope(forecast.A, forecast.b),
            box_frame(forecast.A, forecast.b),
            samples,
            weights,
            float(alpha),
            d_min + theta_l / alpha,
            robust,
        )

    @property
    def horizon(self) -> int:
        return int(self.centers.shape[0])

    def support(self, normals: FloatArray) -> FloatArray:
        """h_K(n_l) per step for unit normals (T, 3) -> (T,) [m]."""
        if self.frame is not None:
            h_shape = self.frame.support(normals)
        else:
            h_shape = (normals @ self._vertices.T).max(axis=-1)
        if not self.robust:
            return h_shape
        projections = np.einsum("tnk,tk->tn", self.samples, normals)
        return h_shape + tail_mean(projections, self.weights, self.alpha)

    def halfspace_offsets(self, normals: FloatArray) -> FloatArray:
        """c_l with n_l^T z_i >= c_l the certified half-space of each step, (T,) [m]."""
        return np.einsum("tk,tk->t", normals, self.centers) + self.support(normals) + self.margin

    def directions(self, points: FloatArray) -> FloatArray:
        """Good unit normals for positions z_i(l) (T, 3): those of O_j moved by the mean error.

        Exact for K when the samples coincide; otherwise a close guess, and any unit normal
        gives a valid (if conservative) half-space.
        """
        shift = np.einsum("tn,tnk->tk", self.weights, self.samples) if self.robust else 0.0
        relative = points - self.centers - shift
        if self.frame is not None:
            return self.frame.outward_directions(relative)
        A = self.shape.A / np.linalg.norm(self.shape.A, axis=1, keepdims=True)
        face = np.argmax(relative @ A.T - self.shape.b / np.linalg.norm(self.shape.A, axis=1), -1)
        return A[face]

    def exact_slack(self, point: FloatArray, step: int) -> float:
        """dist(z_i - z_j, K_l) - margin_l at one step (0-based), by exact projection [m]."""
        relative = np.asarray(point, float) - self.centers[step]
        if self.robust:
            caps = self.weights[step] / self.alpha
            distance = project_inflated(relative, self.shape, self.samples[step], caps).distance
        else:
            distance = point_distance(relative, self.shape)
        return distance - float(self.margin[step])

    @functools.cached_property
    def _vertices(self) -> FloatArray:
        return self.shape.vertices()


@dataclass(frozen=True)
class Certificate:
    """The check of one plan against every neighbour.

    Attributes:
        slack: Per neighbour and step, a lower bound of dist - margin [m], (J, T); exact
            wherever the half-space bound alone was negative.
        exact_checks: Steps that needed the exact projection.
        tolerance: Slack accepted below zero [m] (solver round-off).
    """

    slack: FloatArray
    exact_checks: int
    tolerance: float

    @property
    def certified(self) -> bool:
        return bool(np.all(self.slack >= -self.tolerance))

    @property
    def min_slack(self) -> float:
        return float(self.slack.min()) if self.slack.size else float("inf")


def certify(
    positions: FloatArray,
    neighbours: list[InflatedForecast],
    normals: FloatArray | None = None,
    tolerance: float = 1e-6,
) -> Certificate:
    """Certify planned positions z_i(k+l|k), l = 1..T, (T, 3), against every neighbour.

    Args:
        positions: The plan's positions after the current one [m], (T, 3).
        neighbours: The inflated forecasts, one per neighbour.
        normals: Half-space normals the plan was built with, (J, T, 3), or None.
        tolerance: Accepted negative slack [m].
    """
    positions = np.asarray(positions, float)
    slack = np.empty((len(neighbours), positions.shape[0]))
    exact = 0
    for j, nbr in enumerate(neighbours):
        tries = [nbr.directions(positions)] + ([] if normals is None else [normals[j]])
        slack[j] = np.max(
            [np.einsum("tk,tk->t", n, positions) - nbr.halfspace_offsets(n) for n in tries], axis=0
        )
        for l in np.flatnonzero(slack[j] < -tolerance):
            slack[j, l] = max(slack[j, l], nbr.exact_slack(positions[l], int(l)))
            exact += 1
    return Certificate(slack, exact, tolerance)
