"""Where a period of the halfspace path spends its time: a wall-clock timer round each stage.

Runs the crossing (closed loop, both agents) once to warm up, then again with every stage of
`HalfspaceController` and its helpers wrapped in a timer, and writes milliseconds per period
and calls per period of each. The timers add about a microsecond a call; stages nest (a
stage's time includes the stages it calls).

    python scripts/period_breakdown.py --horizon 5 --samples 10 --out breakdown.json
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import time
from pathlib import Path

from riskmpc import agent as agent_module
from riskmpc.config import load_scenario
from riskmpc.control import certificate, halfspace
from riskmpc.records.run_dir import versions
from riskmpc.runtime.lockstep import run_scenario

ROOT = Path(__file__).resolve().parents[1]
METHODS = {
    halfspace.HalfspaceController: [
        "step", "_plan", "_continued", "_problem", "_period", "_model_along", "_candidate",
        "_solve", "_checks", "_lqr", "_linearisation", "track", "_bound_broken", "_cost",
        "_fallback", "brake_rollout",
    ],
    certificate.InflatedForecasts: ["halfspace_offsets", "directions", "from_forecasts"],
    halfspace.HalfspaceProblem: ["pack", "unpack"],
    halfspace.DaqpQP: ["solve"],
    agent_module.Agent: ["step", "_forecast"],
}  # fmt: skip
FUNCTIONS = ["certify", "split_neighbours", "reciprocal_halfspaces", "_condense"]


def main() -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=int, default=5)
    parser.add_argument("--samples", type=int, default=10)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    scenario = load_scenario(
        ROOT / "scenarios" / "crossing.yaml",
        {"mpc.horizon": args.horizon, "risk.n_samples": args.samples},
    )
    run_scenario(scenario)  # warm up: compiled functions built, caches filled
    seconds: collections.Counter = collections.Counter()
    calls: collections.Counter = collections.Counter()

    def timed(f, label):
        @functools.wraps(f)
        def wrapper(*a, **k):
            start = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                seconds[label] += time.perf_counter() - start
                calls[label] += 1

        return wrapper

    for owner, names in METHODS.items():
        for name in names:
            setattr(owner, name, timed(getattr(owner, name), f"{owner.__name__}.{name}"))
    for name in FUNCTIONS:
        setattr(halfspace, name, timed(getattr(halfspace, name), name))
    result = run_scenario(scenario)
    periods = sum(len(s) for s in result.rollout.steps.values())
    stages = {
        label: {
            "ms_per_period": 1e3 * seconds[label] / periods,
            "calls_per_period": calls[label] / periods,
        }
        for label, _ in seconds.most_common()
    }
    out = {
        "scenario": "scenarios/crossing.yaml",
        "horizon": args.horizon,
        "n_samples": args.samples,
        "periods": periods,
        "stages": stages,
        "versions": versions(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2))
    for label, s in stages.items():
        print(f"{label:38s} {s['ms_per_period']:7.3f} ms  {s['calls_per_period']:5.2f} calls")


if __name__ == "__main__":
    main()
