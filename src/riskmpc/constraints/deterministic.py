"""Deterministic collision avoidance in dual form (paper Proposition 1, with a margin d_min)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from riskmpc.constraints.base import NeighbourData, NeighbourSymbols
from riskmpc.geometry import Polytope, project_point
from riskmpc.solvers.nlp import ProblemBuilder
from riskmpc.types import FloatArray

__all__ = ["DeterministicConstraint", "dual_certificate"]


def dual_certificate(z_i: FloatArray, data: NeighbourData) -> FloatArray:
    """The exact dual lambda of dist(z_i, O^j + z_j) from the projection QP, shape (m,)."""
    shape = Polytope(data.A, data.b).translate(data.center)
    return project_point(z_i, shape).dual


class DeterministicConstraint:
    """dist(z_i, O^j + z_j) >= d_min, imposed through its dual (OBCA).

    There exists lambda >= 0 with (A (z_i - z_j) - b)^T lambda >= d_min and ||A^T lambda||_2 <= 1
    if and only if the distance is at least d_min (strong duality of the projection problem).
    The norm is squared so IPOPT sees a smooth constraint; both forms define the same set.
    """

    name = "deterministic"

    def add(
        self, builder: ProblemBuilder, key: str, z_i: ca.SX, data: NeighbourSymbols
    ) -> list[str]:
        m = data.A.shape[0]
        lam = builder.variable(f"{key}.lam", (m,), lb=0.0)
        residual = data.A @ (z_i - data.center) - data.b
        builder.constrain(f"{key}.dist", data.d_min - ca.dot(residual, lam), -np.inf, 0.0)
        builder.constrain(f"{key}.norm", ca.sumsqr(data.A.T @ lam), -np.inf, 1.0)
        return [f"{key}.lam"]

    def initial_guess(
        self, key: str, z_i: FloatArray, data: NeighbourData
    ) -> dict[str, FloatArray]:
        return {f"{key}.lam": dual_certificate(z_i, data)}
