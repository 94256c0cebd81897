"""Were the QPs DAQP gave up on feasible? A diagnostic of the halfspace path on one run.

Runs `riskmpc run ARGS...` with every failed DAQP solve recorded by kind (hard: every row hard;
levels<k>: the braking QPs' priority levels) and reason. For a QP that cycled or ran out of
iterations or time, HiGHS (SciPy's `linprog`, an independent solver) says whether its hard rows
and bounds have a solution at all: a feasible QP that DAQP cycled on would be worth a second
solver, an infeasible one would not. The HiGHS calls take time inside the run's own budget, so
timings of this run are not the run's.

    python scripts/qp_failure_feasibility.py OUT.json run scenarios/circle16.yaml --out DIR
"""

from __future__ import annotations

import collections
import json
import sys
from pathlib import Path

import numpy as np

from riskmpc.cli import app
from riskmpc.records.run_dir import versions
from riskmpc.solvers import qp as qp_module

sys.path.insert(0, str(Path(__file__).parent))
from uncertified_periods import _feasible  # noqa: E402  (HiGHS on a row mask)

_ASKED = ("cycling", "iteration_limit", "time_limit")


def run_spied(args: list[str], spy) -> None:
    """`riskmpc ARGS...` with `DaqpQP.solve` replaced by `spy` while it runs; a non-zero exit
    raises."""
    solve = qp_module.DaqpQP.solve
    qp_module.DaqpQP.solve = spy
    try:
        app(args)
    except SystemExit as stop:
        if stop.code not in (0, None):
            raise
    finally:
        qp_module.DaqpQP.solve = solve


def main() -> None:
    """The command line (see the module docstring): the output JSON, then `riskmpc` arguments."""
    out, args = Path(sys.argv[1]), sys.argv[2:]
    counts: collections.Counter = collections.Counter()
    solve = qp_module.DaqpQP.solve

    def spy(self, H, g, A, lba, uba, lbx, ubx, priority=None, time_limit_s=None):
        x = solve(self, H, g, A, lba, uba, lbx, ubx, priority, time_limit_s)
        kind = "hard" if priority is None else f"levels{int(np.max(priority))}"
        if x is not None:
            counts[f"{kind}:solved"] += 1
            return x
        why = self.last_failure
        counts[f"{kind}:{why}"] += 1
        if why in _ASKED:
            hard = np.ones(len(A), bool) if priority is None else np.asarray(priority) == 0
            found = _feasible(A, lba, uba, lbx, ubx, hard)
            counts[f"{kind}:{why}:{'feasible' if found else 'infeasible'} (HiGHS)"] += 1
        return x

    run_spied(args, spy)
    result = {"command": args, "qps": dict(sorted(counts.items())), "versions": versions()}
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result["qps"], indent=1))


if __name__ == "__main__":
    main()
