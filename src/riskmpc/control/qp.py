"""The dense convex QP of the halfspace path: min 1/2 x^T H x + g^T x s.t. bounds and rows.

DAQP (a dual active-set method for small dense QPs, PyPI `daqp`) is called through its own
binding. For the halfspace QPs (n_u T variables, a few dozen rows) its setup and solve take a
fraction of a millisecond, about a quarter of the time the same solver takes behind CasADi's
generic `conic` layer; it also takes a different number of rows every call, which the lazy
rows of the halfspace path need.
"""

from __future__ import annotations

from ctypes import c_int

import daqp
import numpy as np

from riskmpc.types import FloatArray

__all__ = ["DaqpQP"]

# DAQP takes finite bounds; this stands for "no bound".
_INF = 1e30
_OPTIMAL = 1


class DaqpQP:
    """DAQP on dense data of any size."""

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
        """The minimiser, or None unless DAQP reports an optimal solution (exit flag 1).

        Args:
            H: Positive definite Hessian, (n, n).
            g: Linear cost, (n,).
            A: Rows, (m, n); lba <= A x <= uba, with +-inf for no bound.
            lbx, ubx: Variable bounds, (n,).
        """
        upper = np.minimum(np.concatenate([ubx, uba]), _INF)
        lower = np.maximum(np.concatenate([lbx, lba]), -_INF)
        x, _, flag, _ = daqp.solve(
            np.ascontiguousarray(H),
            np.ascontiguousarray(g),
            np.ascontiguousarray(A),
            upper,
            lower,
            np.zeros(upper.size, dtype=c_int),
        )
        return np.asarray(x, float) if flag == _OPTIMAL else None
