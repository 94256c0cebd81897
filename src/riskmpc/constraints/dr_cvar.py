"""Data-driven distributionally robust CVaR collision constraints (paper eq. drcvar_final).

For one neighbour j and step l, with error samples w_hat_n (weights p_n), new variables
lambda >= 0, lambda_theta >= 0, t and s_n >= 0 and

    lambda_theta theta - t alpha + sum_n p_n s_n <= 0
    d_min + t - s_n <= [A (z_i - z_j) - b]^T lambda - lambda^T A w_hat_n
    ||A^T lambda||_2 <= 1,   ||A^T lambda||_2 <= lambda_theta

imply sup_P CVaR_{1-alpha}^P[d_min - dist(z_i, O^j + z_j + w)] <= 0 over the type-1 Wasserstein
ball of radius theta around the samples. With uniform weights this is the paper's form.

One lambda for all samples (the paper) or one per sample: both are sound. The paper's Step 1
bounds each sample's inner problem separately (the max over lambda sits inside the constraint on
s_n), so each sample may carry its own lambda_n; sharing one is an extra restriction and hence
more conservative. The norms are squared for IPOPT; with lambda_theta >= 0 the sets are equal.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from riskmpc.config import SupportConfig
from riskmpc.constraints.base import NeighbourData, NeighbourSymbols
from riskmpc.constraints.deterministic import dual_certificate
from riskmpc.solvers.nlp import ProblemBuilder
from riskmpc.types import FloatArray, LambdaSharing

__all__ = ["DRCVaRConstraint", "PolyhedralDRCVaRConstraint"]


class DRCVaRConstraint:
    """DR-CVaR constraint with error support R^3 (paper eq. drcvar_final), the default.

    Args:
        n_samples: Sample slots N_s per step (fixed when the NLP is built).
        lambda_sharing: One lambda for all samples (paper) or one per sample.
    """

    name = "drcvar"

    def __init__(self, n_samples: int, lambda_sharing: LambdaSharing = LambdaSharing.SHARED):
        if n_samples < 1:
            raise ValueError(f"n_samples must be >= 1, got {n_samples}")
        self.n_samples = n_samples
        self.lambda_sharing = LambdaSharing(lambda_sharing)

    @property
    def _n_lambda(self) -> int:
        return 1 if self.lambda_sharing is LambdaSharing.SHARED else self.n_samples

    def _common(
        self, builder: ProblemBuilder, key: str, z_i: ca.SX, data: NeighbourSymbols
    ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
        """Variables and the CVaR budget row; returns (lam, lam_theta, t, s, A^T lam rows, g)."""
        m = data.A.shape[0]
        lam = builder.variable(f"{key}.lam", (self._n_lambda, m), lb=0.0)
        lam_theta = builder.variable(f"{key}.lam_theta", (1,), lb=0.0)
        t = builder.variable(f"{key}.t", (1,))
        s = builder.variable(f"{key}.s", (self.n_samples,), lb=0.0)
        builder.constrain(
            f"{key}.budget",
            lam_theta * data.theta - t * data.alpha + ca.dot(data.weights, s),
            -np.inf,
            0.0,
        )
        residual = data.A @ (z_i - data.center) - data.b  # (m, 1)
        at_lam = lam @ data.A  # rows (A^T lambda_n)^T, (n_lambda, 3)
        # [A (z_i - z_j) - b]^T lambda_n, one entry per sample (broadcast when shared).
        dual_value = ca.repmat(lam @ residual, self.n_samples // self._n_lambda, 1)
        return lam, lam_theta, t, s, at_lam, dual_value

    def add(
        self, builder: ProblemBuilder, key: str, z_i: ca.SX, data: NeighbourSymbols
    ) -> list[str]:
        lam, lam_theta, t, s, at_lam, dual_value = self._common(builder, key, z_i, data)
        at_lam_n = ca.repmat(at_lam, self.n_samples // self._n_lambda, 1)
        shift = ca.sum2(data.samples * at_lam_n)  # lambda_n^T A w_hat_n
        builder.constrain(f"{key}.samples", data.d_min + t - s - (dual_value - shift), -np.inf, 0.0)
        norm_sq = ca.sum2(at_lam * at_lam)
        builder.constrain(f"{key}.norm", norm_sq, -np.inf, 1.0)
        builder.constrain(f"{key}.norm_theta", norm_sq - lam_theta**2, -np.inf, 0.0)
        return [f"{key}.{v}" for v in ("lam", "lam_theta", "t", "s")]

    def initial_guess(
        self, key: str, z_i: FloatArray, data: NeighbourData
    ) -> dict[str, FloatArray]:
        lam = dual_certificate(z_i, data)
        residual = data.A @ (z_i - data.center) - data.b
        margins = residual @ lam - data.samples @ (data.A.T @ lam)
        s = np.maximum(0.0, data.d_min - margins)
        return {
            f"{key}.lam": np.tile(lam, (self._n_lambda, 1)),
            f"{key}.lam_theta": np.array([np.linalg.norm(data.A.T @ lam)]),
            f"{key}.t": np.zeros(1),
            f"{key}.s": s,
        }


class PolyhedralDRCVaRConstraint(DRCVaRConstraint):
    """DR-CVaR constraint with a known polyhedral error support Omega = {w : C w <= h}.

    Adds eta_n >= 0 per sample (paper, after eq. inner4):
        s_n >= d_min + t - [A (z_i - z_j) - b]^T lambda
               + (A^T lambda - C^T eta_n)^T w_hat_n + eta_n^T h,
    ||A^T lambda||_2 <= 1 and ||A^T lambda - C^T eta_n||_2 <= lambda_theta. With eta = 0 it is the
    R^3 constraint, so it is never more conservative.
    """

    name = "drcvar_polyhedral"

    def __init__(
        self,
        n_samples: int,
        support: SupportConfig,
        lambda_sharing: LambdaSharing = LambdaSharing.SHARED,
    ):
        super().__init__(n_samples, lambda_sharing)
        self.C = np.asarray(support.C, dtype=float)
        self.h = np.asarray(support.h, dtype=float)

    def add(
        self, builder: ProblemBuilder, key: str, z_i: ca.SX, data: NeighbourSymbols
    ) -> list[str]:
        lam, lam_theta, t, s, at_lam, dual_value = self._common(builder, key, z_i, data)
        eta = builder.variable(f"{key}.eta", (self.n_samples, self.C.shape[0]), lb=0.0)
        at_lam_n = ca.repmat(at_lam, self.n_samples // self._n_lambda, 1)
        v = at_lam_n - eta @ ca.DM(self.C)  # rows (A^T lambda_n - C^T eta_n)^T
        support_term = ca.sum2(v * data.samples) + eta @ ca.DM(self.h)
        builder.constrain(
            f"{key}.samples", data.d_min + t - s - dual_value + support_term, -np.inf, 0.0
        )
        builder.constrain(f"{key}.norm", ca.sum2(at_lam * at_lam), -np.inf, 1.0)
        builder.constrain(f"{key}.norm_theta", ca.sum2(v * v) - lam_theta**2, -np.inf, 0.0)
        return [f"{key}.{v}" for v in ("lam", "lam_theta", "t", "s", "eta")]

    def initial_guess(
        self, key: str, z_i: FloatArray, data: NeighbourData
    ) -> dict[str, FloatArray]:
        guess = super().initial_guess(key, z_i, data)
        guess[f"{key}.eta"] = np.zeros((self.n_samples, self.C.shape[0]))
        return guess
