"""Why the periods of a run that applied no certified plan had none: a diagnostic of the
halfspace path, on a run directory with audit records.

Each such period is planned again from its record (`HalfspaceController.replay`, no time
budget). For every hard QP that DAQP finds infeasible, its rows are split into families (the
state bounds, the terminal set, the descent envelope, the reciprocal half-spaces, the paper's
half-spaces) and HiGHS (SciPy's `linprog`, an independent solver) is asked which families,
left out, make the rest feasible. For the period's first failing QP, the least L1 violation of
the paper's half-spaces with everything else hard gives the horizon steps l where a plan
cannot keep them, and by how much. The error sets' reach h_S(n) = CVaR_alpha(n^T w) towards
the robot is compared between these periods and as many certified ones.

    python scripts/uncertified_periods.py RUN_DIR --out RUN_DIR/uncertified.json
"""

from __future__ import annotations

import argparse
import collections
import itertools
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import linprog

from riskmpc.config import ScenarioConfig
from riskmpc.control.certificate import InflatedForecasts
from riskmpc.control.halfspace_problem import HalfspaceProblem
from riskmpc.records.run_dir import load_audit, load_summary, versions
from riskmpc.risk import tail_mean
from riskmpc.runner import make_agent_controller, make_dynamics
from riskmpc.solvers import qp as qp_module

FAMILIES = ("state", "terminal", "descent", "reciprocal", "paper")


def _feasible(A, lba, uba, lbx, ubx, keep) -> bool:
    A, lo, hi = A[keep], lba[keep], uba[keep]
    up, down = np.isfinite(hi), np.isfinite(lo)
    found = linprog(
        np.zeros(A.shape[1]),
        A_ub=np.vstack([A[up], -A[down]]),
        b_ub=np.concatenate([hi[up], -lo[down]]),
        bounds=list(zip(lbx, ubx, strict=True)),
        method="highs",
    )
    return found.status == 0


def _least_violation(A, lba, uba, lbx, ubx, paper) -> np.ndarray | None:
    """The least sum of violations s of the paper's rows (A du + s >= lba), the others hard."""
    m, k = A.shape[1], len(paper)
    hard = np.setdiff1d(np.arange(len(A)), paper)
    rows, rhs = [], []
    for r in hard:
        if np.isfinite(uba[r]):
            rows.append(np.r_[A[r], np.zeros(k)])
            rhs.append(uba[r])
        if np.isfinite(lba[r]):
            rows.append(np.r_[-A[r], np.zeros(k)])
            rhs.append(-lba[r])
    for i, r in enumerate(paper):
        slack = np.zeros(k)
        slack[i] = -1.0
        rows.append(np.r_[-A[r], slack])
        rhs.append(-lba[r])
    found = linprog(
        np.r_[np.zeros(m), np.ones(k)],
        A_ub=np.array(rows),
        b_ub=np.array(rhs),
        bounds=list(zip(lbx, ubx, strict=True)) + [(0, None)] * k,
        method="highs",
    )
    return found.x[m:] if found.status == 0 else None


def main() -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    scenario = ScenarioConfig.model_validate(load_summary(args.run)["scenario"])
    dynamics = make_dynamics(scenario.model)
    steps = pd.read_parquet(args.run / "steps.parquet")
    planned = steps[steps.solver_status != ""]  # the last row of each agent is its end state
    uncertified = planned[~planned.certified]
    certified = planned[planned.certified].sample(
        min(len(uncertified), int(planned.certified.sum())), random_state=0
    )

    captured: list[tuple] = []
    solve = qp_module.DaqpQP.solve

    def spy(self, H, g, A, lba, uba, lbx, ubx, priority=None, time_limit_s=None):
        x = solve(self, H, g, A, lba, uba, lbx, ubx, priority, None)
        if x is None and priority is None:
            # The caller's row layout (HalfspaceController._solve): the bound rows, then one
            # block per family of half-spaces, the reciprocal ones first where there are any.
            caller = sys._getframe(1).f_locals
            sizes = [j.size for j, _ in caller["picked"]]
            recip = len(caller["period"].reciprocal_offsets) > 0
            captured.append(
                (A.copy(), lba.copy(), uba.copy(), lbx.copy(), ubx.copy(), sizes, recip)
            )
        return x

    qp_module.DaqpQP.solve = spy
    fixes: collections.Counter = collections.Counter()
    violated_rows: dict[int, list[float]] = collections.defaultdict(list)
    first_step: collections.Counter = collections.Counter()
    worst: list[float] = []
    reach: dict[str, dict[int, list[float]]] = {
        "uncertified": collections.defaultdict(list),
        "certified": collections.defaultdict(list),
    }
    n_failed = 0
    for label, rows in (("uncertified", uncertified), ("certified", certified)):
        for (agent, step), _ in rows.groupby(["agent", "step"]):
            audit = load_audit(args.run, agent)
            c = make_agent_controller(scenario, dynamics)
            T = c.config.horizon
            params, guess = audit["params"][step], audit["initial_guess"][step]
            params = params[~np.isnan(params)]
            problem = HalfspaceProblem.unpack(params, dynamics.n_x, T)
            shapes = InflatedForecasts.from_forecasts(
                list(problem.neighbours), problem.theta, problem.alpha, problem.d_min, c.mode, T
            )
            if len(shapes):
                towards = problem.x0[dynamics.position_index][None, None] - shapes.centers
                towards /= np.linalg.norm(towards, axis=-1, keepdims=True)
                h_s = tail_mean(
                    np.einsum("jtnk,jtk->jtn", shapes.samples, towards),
                    shapes.weights,
                    shapes.alpha,
                )
                for l in range(T):
                    reach[label][l + 1].extend(h_s[:, l].tolist())
            if label == "certified":
                continue
            captured.clear()
            c.replan(params, guess[~np.isnan(guess)])
            n_b, n_r = len(c._bounded), len(c._rest)
            n_f = T if c._floor is not None else 0
            for q, (A, lba, uba, lbx, ubx, sizes, recip) in enumerate(captured):
                n_failed += 1
                start = T * n_b + n_r + n_f
                recip_rows = sizes[0] if recip else 0
                groups = {
                    "state": np.arange(T * n_b),
                    "terminal": T * n_b + np.arange(n_r),
                    "descent": T * n_b + n_r + np.arange(n_f),
                    "reciprocal": start + np.arange(recip_rows),
                    "paper": np.arange(start + recip_rows, len(A)),
                }
                if _feasible(A, lba, uba, lbx, ubx, np.ones(len(A), bool)):
                    fixes["feasible for HiGHS"] += 1
                    continue
                for size in (1, 2):
                    found = []
                    for drop in itertools.combinations(FAMILIES, size):
                        keep = np.ones(len(A), bool)
                        for name in drop:
                            keep[groups[name]] = False
                        if _feasible(A, lba, uba, lbx, ubx, keep):
                            found.append("+".join(drop))
                    if found:
                        fixes["feasible without " + " or ".join(found)] += 1
                        break
                else:
                    fixes["infeasible without any two families"] += 1
                if q == 0 and len(groups["paper"]):
                    slack = _least_violation(A, lba, uba, lbx, ubx, groups["paper"])
                    if slack is None:
                        continue
                    nu = dynamics.n_u
                    at = [
                        int(np.flatnonzero(np.abs(A[r]) > 0).max() // nu) + 1
                        for r in groups["paper"]
                    ]
                    hit = [(l, s) for l, s in zip(at, slack, strict=True) if s > 1e-6]
                    for l, s in hit:
                        violated_rows[l].append(float(s))
                    if hit:
                        first_step[min(l for l, _ in hit)] += 1
                        worst.append(max(s for _, s in hit))

    def spread(values: dict[int, list[float]]) -> dict[str, Any]:
        return {
            str(l): {"median_m": float(np.median(v)), "p90_m": float(np.percentile(v, 90))}
            for l, v in sorted(values.items())
        }

    result = {
        "run": str(args.run),
        "periods": int(len(planned)),
        "uncertified_periods": int(len(uncertified)),
        "statuses": uncertified.solver_status.value_counts().to_dict(),
        "infeasible_hard_qps": n_failed,
        "feasible_without": dict(fixes.most_common()),
        "paper_rows_violated_by_step": {
            str(l): {"rows": len(v), "median_m": float(np.median(v))}
            for l, v in sorted(violated_rows.items())
        },
        "first_violated_step": {str(k): v for k, v in sorted(first_step.items())},
        "largest_violation_per_period_m": {
            "median": float(np.median(worst)) if worst else None,
            "p90": float(np.percentile(worst, 90)) if worst else None,
        },
        "error_set_reach_h_s_towards_robot": {k: spread(v) for k, v in reach.items()},
        "versions": versions(),
    }
    args.out.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if k != "versions"}, indent=1)[:3000])


if __name__ == "__main__":
    main()
