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
_SOFT_OPTIMAL = 2  # optimal, with soft rows violated
# Hierarchical only (daqp's hierarchical.c): a level's solve failed (its iterations ran out, or
# it cycled), and DAQP returned the point it had before that level, which keeps the earlier
# levels only where they were solved. It is accepted where it keeps the hard rows and the
# bounds (`_HARD_TOL`), and flagged (`last_partial`): the caller checks what it keeps.
_PARTIAL = 3
_HARD_TOL = 1e-6
_SOFT = 8  # DAQP's sense flag of a soft row
_RHO_SOFT = 1e-6
_ITER_LIMIT = 10_000  # DAQP's default
# DAQP looks at its clock only every 32nd iteration, and not on every path through its loop
# (daqp.c, 0.11.0): a soft QP ran 30 ms against a 10 ms limit. So a time limit also caps the
# iterations, at the time left over the measured cost of one, with this much headroom.
_ITER_HEADROOM = 1.2
_FIRST_ITER_S = 2e-5  # the cost of one iteration [s] until one is measured
_ITER_MEMORY = 0.8  # weight of the earlier QPs in that cost, per QP
_C_INT = np.dtype(c_int)  # DAQP's int arrays (the ctypes type, converted once)
# DAQP's exit flags (daqp's constants.h) by the name a failure is counted under.
FAILURE_NAMES = {
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined",
    -7: "time_limit",
    -8: "unsupported",
    3: "partial",  # hierarchical: a level failed, and the point DAQP kept breaks a hard row
    4: "inexact",  # "optimal" with a hard row still violated by more than its tolerance
}


class DaqpQP:
    """DAQP on dense data of any size."""

    def __init__(self) -> None:
        # The cost of one iteration [s]: recent QPs' seconds over their iterations, so that the
        # long QPs (whose iterations cost more: more rows active) weigh most.
        self.iteration_s = _FIRST_ITER_S
        self._seconds, self._iterations = 0.0, 0
        self.last_failure: str | None = None  # why the last solve returned None
        self.last_partial = False  # the last solution left its later levels unsolved
        self.last_iterations = 0  # DAQP's iterations in the last solve

    def iteration_limit(self, time_limit_s: float | None) -> int:
        """The iterations DAQP may take within `time_limit_s` [s] (None: its default)."""
        if time_limit_s is None:
            return _ITER_LIMIT
        return int(min(max(_ITER_HEADROOM * time_limit_s / self.iteration_s, 32), _ITER_LIMIT))

    def solve(
        self,
        H: FloatArray,
        g: FloatArray,
        A: FloatArray,
        lba: FloatArray,
        uba: FloatArray,
        lbx: FloatArray,
        ubx: FloatArray,
        priority: np.ndarray | None = None,
        time_limit_s: float | None = None,
    ) -> FloatArray | None:
        """The minimiser, or None unless DAQP reports an optimal solution.

        Args:
            H: Positive definite Hessian, (n, n).
            g: Linear cost, (n,).
            A: Rows, (m, n); lba <= A x <= uba, with +-inf for no bound.
            lbx, ubx: Variable bounds, (n,) (always hard).
            priority: Each row's level, (m,) int, or None: every row hard. Level 0 is hard;
                the rows of level 1, 2, ... may be violated, the earlier level first kept as
                well as it can be (least squares), then the next. With level 1 only, DAQP's
                soft rows (its `rho_soft`), meant to minimise the cost plus 1/(2 rho_soft)
                times each row's normalised violation squared: DAQP 0.11 stops short of that
                minimum (on the braking QPs of a 16-robot circle, a median 32 % above it;
                `scripts/soft_qp_optimality.py`), and the fallback chain was tuned with what
                it gives (the exact minimum, tried in b6ede91, did not certify more periods:
                docs/performance.md). With more levels, its hierarchical QP (lexicographic:
                no violation of a level is traded for a later level, whatever the sizes).
                DAQP normalises every row, so scaling a row cannot weight it. A solution that
                uses them is "soft optimal" (exit flag 2), accepted here.
            time_limit_s: Wall time DAQP may take [s] (it stops, and this returns None); None:
                no limit. It also caps the iterations (`iteration_limit`).
        """
        levels = np.zeros(A.shape[0], int) if priority is None else np.asarray(priority, int)
        top = int(levels.max()) if levels.size else 0
        options = {}
        if top > 1:  # DAQP's levels are contiguous: sort the rows by level
            order = np.argsort(levels, kind="stable")
            A, lba, uba, levels = A[order], lba[order], uba[order], levels[order]
            # The end of every level, counting the variable bounds (hard, with level 0).
            ends = lbx.size + np.searchsorted(levels, np.unique([0, *levels]), side="right")
            options["break_points"] = np.ascontiguousarray(ends, dtype=_C_INT)
        upper = np.minimum(np.concatenate([ubx, uba]), _INF)
        lower = np.maximum(np.concatenate([lbx, lba]), -_INF)
        sense = np.zeros(upper.size, dtype=_C_INT)
        if top == 1:
            sense[lbx.size :][levels == 1] = _SOFT
        x, _, flag, info = daqp.solve(
            np.ascontiguousarray(H),
            np.ascontiguousarray(g),
            np.ascontiguousarray(A),
            upper,
            lower,
            sense,
            rho_soft=_RHO_SOFT,
            time_limit=0.0 if time_limit_s is None else max(float(time_limit_s), 1e-4),
            iter_limit=self.iteration_limit(time_limit_s),
            **options,
        )
        iterations, seconds = info.get("iterations", 0), info.get("solve_time", 0.0)
        self.last_iterations = int(iterations)
        if iterations > 0 and seconds > 0:
            self._seconds = _ITER_MEMORY * self._seconds + seconds
            self._iterations = _ITER_MEMORY * self._iterations + iterations
            self.iteration_s = self._seconds / self._iterations
        accepted = (_OPTIMAL,) if top == 0 else (_OPTIMAL, _SOFT_OPTIMAL)
        x = np.asarray(x, float)
        self.last_partial = (
            flag == _PARTIAL and top > 1 and _keeps_hard(x, A, lba, uba, lbx, ubx, levels)
        )
        if flag in accepted or self.last_partial:
            self.last_failure = None
            return x
        self.last_failure = FAILURE_NAMES.get(flag, f"flag {flag}")
        return None


def _keeps_hard(x, A, lba, uba, lbx, ubx, levels) -> bool:
    """x is finite and keeps the bounds and the hard rows (level 0) to within _HARD_TOL."""
    if not np.all(np.isfinite(x)):
        return False
    hard = levels == 0
    Ax = A[hard] @ x
    rows = np.all(Ax >= lba[hard] - _HARD_TOL) and np.all(Ax <= uba[hard] + _HARD_TOL)
    return bool(rows and np.all(x >= lbx - _HARD_TOL) and np.all(x <= ubx + _HARD_TOL))
