"""How well are the braking QPs' soft rows solved? DAQP's soft rows against the exact minimum.

Runs `riskmpc run ARGS...` and keeps every QP with soft rows (priority level 1 only: the braking
QP of `fallback:brake`). After the run each is solved again, one at a time:
- `DaqpQP.solve` as shipped: DAQP's own soft rows (its sense flag 8, `rho_soft` = 1e-6);
- DAQP on the same problem with one explicit slack per soft row, a hard QP (`_with_slacks`);
- Clarabel, an interior-point solver, on that slack QP: its minimum is the yardstick.
Each answer is scored on one cost, 1/2 x^T H x + g^T x + 1/(2 rho) sum_i t_i^2 with t_i soft row
i's normalised violation (what DAQP's soft rows are meant to minimise), and the report gives
each method's excess over the minimum, its time and its iterations.

    python scripts/soft_qp_optimality.py OUT.json run scenarios/circle16.yaml --out DIR
"""

from __future__ import annotations

import json
import sys
import time
from ctypes import c_int
from pathlib import Path

import clarabel
import daqp
import numpy as np
import scipy.sparse as sp

from riskmpc.records.run_dir import versions
from riskmpc.solvers import qp as qp_module

sys.path.insert(0, str(Path(__file__).parent))
from qp_failure_feasibility import run_spied  # noqa: E402  (riskmpc ARGS with a QP spy)

_RHO = 1e-6  # DAQP's default rho_soft, which DaqpQP uses
_NAMES = ("H", "g", "A", "lba", "uba", "lbx", "ubx", "priority")


def _with_slacks(q: dict) -> tuple[np.ndarray, ...]:
    """The QP with one slack s_i >= 0 per soft row (variables after x):
    a_i x + ||a_i|| s_i >= lba_i, a_i x - ||a_i|| s_i <= uba_i, and 1/(2 rho) ||s||^2 added."""
    H, g, A, lba, uba, lbx, ubx = (q[k] for k in _NAMES[:7])
    n, rows = H.shape[0], np.flatnonzero(q["priority"] == 1)
    m = rows.size
    scale = np.linalg.norm(A[rows], axis=1)
    H2 = np.block([[H, np.zeros((n, m))], [np.zeros((m, n)), np.eye(m) / _RHO]])
    slack = np.zeros((A.shape[0], m))
    slack[rows, np.arange(m)] = scale
    upper = np.isfinite(uba[rows])  # a soft row's finite upper side: a row of its own, with -s
    extra = np.zeros((int(upper.sum()), n + m))
    extra[:, :n] = A[rows[upper]]
    extra[np.arange(len(extra)), n + np.flatnonzero(upper)] = -scale[upper]
    lower_only = uba.copy()
    lower_only[rows] = np.inf
    return (
        H2,
        np.concatenate([g, np.zeros(m)]),
        np.vstack([np.hstack([A, slack]), extra]),
        np.concatenate([lba, np.full(len(extra), -np.inf)]),
        np.concatenate([lower_only, uba[rows[upper]]]),
        np.concatenate([lbx, np.zeros(m)]),
        np.concatenate([ubx, np.full(m, np.inf)]),
    )


def _cost(q: dict, x: np.ndarray) -> float:
    """The soft QP's cost at x, its soft rows' normalised violations squared included."""
    A, soft = q["A"], q["priority"] == 1
    norms = np.linalg.norm(A, axis=1)
    below = np.maximum((q["lba"] - A @ x) / norms, 0.0)
    above = np.maximum((A @ x - q["uba"]) / norms, 0.0)
    t = np.where(soft, np.maximum(below, above), 0.0)
    return float(0.5 * x @ q["H"] @ x + q["g"] @ x + 0.5 / _RHO * np.sum(t**2))


def _daqp_slack(q: dict) -> tuple[np.ndarray | None, int]:
    """DAQP on the slack QP, every row hard: (x or None, iterations)."""
    H, g, A, lba, uba, lbx, ubx = _with_slacks(q)
    upper = np.minimum(np.concatenate([ubx, uba]), qp_module._INF)
    lower = np.maximum(np.concatenate([lbx, lba]), -qp_module._INF)
    x, _, flag, info = daqp.solve(H, g, A, upper, lower, np.zeros(upper.size, dtype=c_int))
    n = q["H"].shape[0]
    return (np.asarray(x, float)[:n] if flag == 1 else None), int(info["iterations"])


def _clarabel(q: dict) -> np.ndarray | None:
    """Clarabel on the slack QP, to tight tolerances."""
    H, g, A, lba, uba, lbx, ubx = _with_slacks(q)
    eye = np.eye(len(g))
    M, b = np.vstack([-A, A, -eye, eye]), np.concatenate([-lba, uba, -lbx, ubx])
    keep = np.isfinite(b)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    solution = clarabel.DefaultSolver(
        sp.triu(sp.csc_matrix(H)).tocsc(),
        g,
        sp.csc_matrix(M[keep]),
        b[keep],
        [clarabel.NonnegativeConeT(int(keep.sum()))],
        settings,
    ).solve()
    return np.array(solution.x)[: q["H"].shape[0]] if str(solution.status) == "Solved" else None


def _stats(values: list[float]) -> dict:
    v = np.asarray(values, float)
    if not v.size:
        return {}
    return {
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p90": float(np.quantile(v, 0.9)),
        "max": float(v.max()),
    }


def _compare(q: dict) -> dict | None:
    """Both DAQP answers against Clarabel's minimum, or None if Clarabel finds none."""
    best = _clarabel(q)
    if best is None:
        return None
    minimum = _cost(q, best)
    shipped = qp_module.DaqpQP()
    start = time.perf_counter()
    soft = shipped.solve(*(q[k] for k in _NAMES))
    soft_s = time.perf_counter() - start
    start = time.perf_counter()
    slack, slack_iterations = _daqp_slack(q)
    slack_s = time.perf_counter() - start

    def excess(x):
        return None if x is None else (_cost(q, x) - minimum) / abs(minimum)

    return {
        "soft_rows": int(np.sum(q["priority"] == 1)),
        "daqp_soft": (excess(soft), 1e3 * soft_s, shipped.last_iterations),
        "daqp_slack": (excess(slack), 1e3 * slack_s, slack_iterations),
    }


def main() -> None:
    """The command line (see the module docstring): the output JSON, then `riskmpc` arguments."""
    out, args = Path(sys.argv[1]), sys.argv[2:]
    kept: list[dict] = []
    solve = qp_module.DaqpQP.solve

    def spy(self, H, g, A, lba, uba, lbx, ubx, priority=None, time_limit_s=None):
        if priority is not None and len(priority) and int(np.max(priority)) == 1:
            data = (H, g, A, lba, uba, lbx, ubx, np.asarray(priority, int))
            kept.append({k: np.array(v, copy=True) for k, v in zip(_NAMES, data, strict=True)})
        return solve(self, H, g, A, lba, uba, lbx, ubx, priority, time_limit_s)

    run_spied(args, spy)
    rows = [r for r in map(_compare, kept) if r is not None]
    methods = {}
    for name in ("daqp_soft", "daqp_slack"):
        answers = [r[name] for r in rows]
        excess = [e for e, _, _ in answers if e is not None]
        methods[name] = {
            "unsolved": sum(e is None for e, _, _ in answers),
            "relative_excess_over_the_minimum": _stats(excess),
            "share_more_than_1e-6_above": float(np.mean(np.array(excess) > 1e-6)),
            "milliseconds": _stats([t for _, t, _ in answers]),
            "iterations": _stats([i for _, _, i in answers]),
        }
    result = {
        "command": args,
        "soft_qps": len(kept),
        "with_a_minimum": len(rows),
        "soft_rows": _stats([r["soft_rows"] for r in rows]),
        "methods": methods,
        "versions": versions(),
    }
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if k != "versions"}, indent=1))


if __name__ == "__main__":
    main()
