"""The contract of a collision constraint and the data it is given.

A constraint adds, for one (neighbour j, horizon step l), its own decision variables and
inequalities to the NLP. All data — predicted position, shape, error samples — are NLP
parameters, so the problem is built once and only re-parameterised each control period.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from riskmpc.geometry.inflated import BoxFrame, box_frame
from riskmpc.geometry.polytope import yaw_matrix
from riskmpc.solvers.nlp import ProblemBuilder
from riskmpc.types import FloatArray

__all__ = [
    "CollisionConstraint",
    "NeighbourData",
    "NeighbourForecast",
    "NeighbourSymbols",
    "effective_arrays",
    "effective_samples",
]


@dataclass(frozen=True)
class NeighbourSymbols:
    """Symbolic (parameter) data of one (neighbour, step); shapes as in `NeighbourData`."""

    center: ca.SX
    A: ca.SX
    b: ca.SX
    samples: ca.SX
    weights: ca.SX
    theta: ca.SX
    alpha: ca.SX
    d_min: ca.SX


@dataclass(frozen=True)
class NeighbourData:
    """Numeric data of one (neighbour j, step l) as the controlled agent i sees it.

    Attributes:
        center: Predicted position z_j(k+l|k) [m], (3,).
        A: Shape normals A^j(k) of O^j = {p : A p <= b} at the origin, (m, 3).
        b: Offsets b^j(k) [m], (m,).
        samples: Error samples w_hat_n of w_j^(l) [m], (N_s, 3); unused slots are zero.
        weights: Empirical weights, (N_s,); sum to 1 (1/n on the n used slots).
        theta: Wasserstein radius theta [m] for this step.
        alpha: CVaR level alpha.
        d_min: Safety margin d_min [m].
    """

    center: FloatArray
    A: FloatArray
    b: FloatArray
    samples: FloatArray
    weights: FloatArray
    theta: float
    alpha: float
    d_min: float


class CollisionConstraint(Protocol):
    """Adds the collision constraint C(z_i, z_j) <= 0 of one (neighbour, step) to an NLP."""

    name: str

    def add(
        self, builder: ProblemBuilder, key: str, z_i: ca.SX, data: NeighbourSymbols
    ) -> list[str]:
        """Declare variables and constraints; return the names of the variable blocks made.

        Block names are `f"{key}.{suffix}"`; the controller links the same suffix across steps
        for warm starts.
        """
        ...

    def initial_guess(
        self, key: str, z_i: FloatArray, data: NeighbourData
    ) -> dict[str, FloatArray]:
        """A starting point for this constraint's variables, given a guess of z_i."""
        ...


def effective_samples(
    samples: FloatArray, weights: FloatArray, theta: float
) -> tuple[FloatArray, FloatArray, float]:
    """Apply the warm-up rule to one step's samples.

    With no samples yet (all weights zero) the DR-CVaR constraint must reduce to the
    deterministic one (docs/method.md): a single zero error of weight one with theta = 0
    does exactly that, because min_t [-t alpha + (d_min + t - g)^+] = alpha (d_min - g).
    """
    total = float(np.sum(weights))
    if total > 0:
        return samples, weights, theta
    w = np.zeros_like(weights)
    w[0] = 1.0
    return np.zeros_like(samples), w, 0.0


def effective_arrays(
    samples: FloatArray, weights: FloatArray, theta: float | FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """`effective_samples` for every step at once: samples (T, N_s, 3), weights (T, N_s) and
    theta (one, or per step (T,)) -> the same with the warm-up rule applied, theta per step."""
    has = np.sum(weights, axis=-1) > 0
    warm = np.zeros_like(weights)
    warm[..., 0] = 1.0
    return (
        np.where(has[..., None, None], samples, 0.0),
        np.where(has[..., None], weights, warm),
        np.where(has, np.asarray(theta, float), 0.0),
    )


@dataclass(frozen=True)
class NeighbourForecast:
    """Everything agent i knows about neighbour j over the horizon l = 1..T.

    Attributes:
        centers: Predicted positions z_j(k+l|k) [m], (T, 3).
        A: Shape normals A^j(k) at the origin, (m, 3); orientation held over the horizon.
        b: Shape offsets b^j(k) [m], (m,).
        samples: Error samples of w_j^(l) [m], (T, N_s, 3); zero where unused.
        weights: Sample weights, (T, N_s); each row sums to 1 or (no samples yet) to 0.
        plan: Where both robots take j to be for their reciprocal half-space [m], (T, 3): j's
            shared plan (without prediction noise) or its present position; None: no such
            half-space (a static obstacle).
    """

    centers: FloatArray
    A: FloatArray
    b: FloatArray
    samples: FloatArray
    weights: FloatArray
    plan: FloatArray | None = None

    @functools.cached_property
    def frame(self) -> BoxFrame | None:
        """The shape as a centred box (`riskmpc.geometry.inflated.box_frame`), or None."""
        return box_frame(self.A, self.b)

    @classmethod
    def of_box(
        cls,
        centers: FloatArray,
        size: FloatArray,
        yaw: float,
        samples: FloatArray,
        weights: FloatArray,
        plan: FloatArray | None = None,
    ) -> NeighbourForecast:
        """A forecast of a box of side lengths `size` [m] turned by `yaw` [rad], with its
        frame known (once per neighbour and period: no need to recognise it from A, b)."""
        R = yaw_matrix(yaw)
        half = 0.5 * np.asarray(size, dtype=np.float64)
        forecast = cls(
            centers, np.vstack([R.T, -R.T]), np.concatenate([half, half]), samples, weights, plan
        )
        forecast.__dict__["frame"] = BoxFrame(R, half)  # the cached property's own slot
        return forecast

    def at(self, step: int, theta: float, alpha: float, d_min: float) -> NeighbourData:
        """The data of horizon step `step` (1-based), with the warm-up rule applied."""
        samples, weights, theta_eff = effective_samples(
            self.samples[step - 1], self.weights[step - 1], theta
        )
        return NeighbourData(
            self.centers[step - 1], self.A, self.b, samples, weights, theta_eff, alpha, d_min
        )
