"""A period's wall time on the crossing, as the least over several identical runs.

Runs the crossing (closed loop, both agents, a 10 s budget so that no period is cut) once to
warm up, then `--repeats` times. The runs are the same computation, so each period's least time
over them is that period without the machine's interruptions: on this project's noisy VMs the
median of those least times moves far less from one invocation to the next than one run's
median. Writes that median and mean over the first agent's periods, each run's own median, a
digest of every plan (the same digest: the same plans) and the versions, whose
`riskmpc_source` names the commit. To compare two commits on one machine, alternate them:

    python scripts/period_time.py --horizon 5 --samples 10 --repeats 6 --out new.json
    PYTHONPATH=OTHER_TREE/src python scripts/period_time.py ... --out old.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

from riskmpc.config import load_scenario
from riskmpc.records.run_dir import versions
from riskmpc.runtime.lockstep import run_scenario

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=int, default=5)
    parser.add_argument("--samples", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=6)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    scenario = load_scenario(
        ROOT / "scenarios" / "crossing.yaml",
        {"mpc.horizon": args.horizon, "risk.n_samples": args.samples, "mpc.time_budget_s": 10.0},
    )
    run_scenario(scenario)  # warm up: compiled functions built, caches filled
    times, digests = [], set()
    for _ in range(args.repeats):
        steps = run_scenario(scenario).rollout.steps
        times.append([s.result.solve_time_s for s in next(iter(steps.values()))])
        digest = hashlib.sha256()
        for agent_steps in steps.values():
            for s in agent_steps:
                digest.update(np.ascontiguousarray(s.result.states).tobytes())
        digests.add(digest.hexdigest())
    least = 1e3 * np.min(np.array(times), axis=0)
    out = {
        "scenario": "scenarios/crossing.yaml",
        "horizon": args.horizon,
        "n_samples": args.samples,
        "repeats": args.repeats,
        "periods": len(least),
        "least_median_ms": float(np.median(least)),
        "least_mean_ms": float(np.mean(least)),
        "run_medians_ms": [float(1e3 * np.median(t)) for t in times],
        "plans_sha256": sorted(digests),
        "versions": versions(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2))
    print(
        f"least time a period: median {out['least_median_ms']:.3f} ms, mean "
        f"{out['least_mean_ms']:.3f} ms over {len(least)} periods ({args.repeats} runs)"
    )


if __name__ == "__main__":
    main()
