"""Dense convex QP solvers for the halfspace path: min 1/2 x^T H x + g^T x s.t. bounds and rows.

DAQP (a dual active-set method for small dense QPs) is called directly through its Python
binding: for the halfspace QPs (n_u T variables) its setup and solve take a fraction of a
millisecond, a quarter of the time the same solver takes behind CasADi's generic `conic` layer.
The CasADi plugins stay available for comparison (`solver.qp_solver`).
"""

from __future__ import annotations

from ctypes import c_int
from typing import Protocol

import casadi as ca
import numpy as np

from riskmpc.types import FloatArray

__all__ = ["CasadiQP", "DaqpQP", "DenseQP", "make_qp"]

# DAQP takes finite bounds; this stands for "no bound".
_INF = 1e30


class DenseQP(Protocol):
    """A QP solver of fixed size: n variables, m general rows."""

    def solve(
        self,
        H: FloatArray,
        g: FloatArray,
        A: FloatArray,
        lba: FloatArray,
        uba: FloatArray,
        lbx: FloatArray,
        ubx: FloatArray,
    ) -> FloatArray | None:
        """The minimiser, or None when the solver reports anything but an optimal solution."""
        ...


class DaqpQP:
    """DAQP through its own binding (PyPI `daqp`)."""

    def __init__(self, n: int, m: int) -> None:
        import daqp

        self._daqp = daqp
        self._sense = np.zeros(n + m, dtype=c_int)

    def solve(self, H, g, A, lba, uba, lbx, ubx):
        upper = np.minimum(np.concatenate([ubx, uba]), _INF)
        lower = np.maximum(np.concatenate([lbx, lba]), -_INF)
        x, _, flag, _ = self._daqp.solve(
            np.ascontiguousarray(H),
            np.ascontiguousarray(g),
            np.ascontiguousarray(A),
            upper,
            lower,
            self._sense.copy(),
        )
        # 1: optimal; 2: optimal within the soft-constraint tolerance (none are used here).
        return np.asarray(x, float) if flag == 1 else None


class CasadiQP:
    """Any of CasADi's conic plugins, given dense matrices."""

    _OPTIONS = {
        "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-5, "eps_rel": 1e-5, "polish": True}},
        "qpoases": {"printLevel": "none", "sparse": False},
    }

    def __init__(self, plugin: str, n: int, m: int) -> None:
        options = {"print_time": False, "error_on_fail": False, **self._OPTIONS.get(plugin, {})}
        self._conic = ca.conic(
            "halfspace",
            plugin,
            {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)},
            options,
        )

    def solve(self, H, g, A, lba, uba, lbx, ubx):
        sol = self._conic(h=H, g=g, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
        x = np.asarray(sol["x"]).ravel()
        return x if self._conic.stats().get("success", False) else None


def make_qp(name: str, n: int, m: int) -> DenseQP:
    """The solver a `solver.qp_solver` value names, for n variables and m rows."""
    return DaqpQP(n, m) if name == "daqp" else CasadiQP(name, n, m)
