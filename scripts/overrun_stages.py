"""Which stages run past the budget in the periods that end later than the budget plus their own
longest QP: a diagnostic of the halfspace path's hard budget on one run.

Runs the scenario with every stage of `HalfspaceController` wrapped in a timer and writes, for
each such period, its length, its longest QP, the reserves it planned with, and every stage call
that ended after the budget (name, start and duration, ms from the period's start). The timers
move the run's timings a little: count its periods again without them.

    python scripts/overrun_stages.py SCENARIO OUT.json [section.field=value ...]
"""

from __future__ import annotations

import functools
import json
import sys
import time
from collections.abc import Callable
from typing import Any

from riskmpc.config import load_scenario
from riskmpc.control import halfspace
from riskmpc.records.run_dir import versions
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.solvers import qp as qp_module

STAGES = [
    "_plan", "_fallback", "_braking_plan", "_checks", "brake_rollout", "_escape_rollout",
    "_model_along", "_candidate", "_solve", "_period",
]  # fmt: skip


def main() -> None:
    """The command line (see the module docstring)."""
    path, out = sys.argv[1], sys.argv[2]
    overrides = dict(item.split("=", 1) for item in sys.argv[3:])
    scenario = load_scenario(path, overrides)
    budget = scenario.mpc.time_budget_s
    period: dict[str, Any] = {"calls": [], "start": None}
    found: list[dict[str, Any]] = []

    def timed(name: str, f: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(f)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            began = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                if period["start"] is not None:
                    took = time.perf_counter() - began
                    period["calls"].append((name, began - period["start"], took))

        return wrapper

    cls = halfspace.HalfspaceController
    for name in STAGES:
        setattr(cls, name, timed(name, getattr(cls, name)))
    qp_module.DaqpQP.solve = timed("qp", qp_module.DaqpQP.solve)  # type: ignore[method-assign]
    step = cls.step

    def timed_step(self: halfspace.HalfspaceController, *args: Any, **kwargs: Any) -> Any:
        period["start"], period["calls"] = time.perf_counter(), []
        reserves = (self._before_qp.seconds, self._after_qp.seconds, self._last_resort.seconds)
        try:
            result = step(self, *args, **kwargs)
        finally:
            total = time.perf_counter() - period["start"]
            calls, period["start"] = period["calls"], None
        longest = max((took for name, _, took in calls if name == "qp"), default=0.0)
        if total > budget + longest:
            found.append(
                {
                    "total_ms": 1e3 * total,
                    "longest_qp_ms": 1e3 * longest,
                    "beyond_ms": 1e3 * (total - budget - longest),
                    "status": result.solver_status,
                    "reserve_ms": {
                        kind: 1e3 * seconds
                        for kind, seconds in zip(
                            ("before_qp", "after_qp", "last_resort"), reserves, strict=True
                        )
                    },
                    "late_calls_ms": [
                        (name, 1e3 * began, 1e3 * took)
                        for name, began, took in calls
                        if began + took > budget
                    ],
                }
            )
        return result

    cls.step = timed_step  # type: ignore[method-assign]
    run = run_scenario(scenario)
    record = {
        "command": "python scripts/overrun_stages.py " + " ".join(sys.argv[1:]),
        "exit_status": str(run.rollout.exit_status),
        "budget_s": budget,
        "periods": found,
        "versions": versions(),
    }
    with open(out, "w") as stream:
        json.dump(record, stream, indent=1)
    print(f"{len(found)} periods beyond the budget plus their longest QP; wrote {out}")


if __name__ == "__main__":
    main()
