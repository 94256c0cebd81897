"""Model mismatch: one recorded input sequence through the numerical model and the MuJoCo plant.

    python -m riskmpc.experiments.mismatch RUN_DIR [--duration 0.5] [--low-level rate|direct]

reads a run directory's steps.parquet (the commands every agent applied), feeds the first
`duration` seconds of them open loop to both plants from the scenario's start, and prints the
position difference per agent at each control instant.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from riskmpc.config import scenario_from_dict
from riskmpc.runner import make_dynamics, make_plant
from riskmpc.types import FloatArray

__all__ = ["replay_commands"]


def replay_commands(
    run_dir: str | Path, duration: float, low_level: str = "rate"
) -> dict[str, dict[str, FloatArray]]:
    """Positions (n+1, 3) per plant kind and agent under the run's first `duration` s of commands.

    Args:
        run_dir: A run directory written by `riskmpc run`.
        duration: Seconds of commands to replay (whole control periods).
        low_level: The MuJoCo plant's sim.low_level.
    """
    run_dir = Path(run_dir)
    raw = json.loads((run_dir / "summary.json").read_text())["scenario"]
    steps = pd.read_parquet(run_dir / "steps.parquet")
    out: dict[str, dict[str, FloatArray]] = {}
    for kind in ("numerical", "mujoco"):
        scenario = scenario_from_dict(raw, {"sim.plant": kind, "sim.low_level": low_level})
        dyn = make_dynamics(scenario.model)
        plant = make_plant(scenario, dyn)
        n = round(duration / plant.control_dt)
        states = plant.reset(seed=scenario.seed)
        track = {a: [states[a][:3]] for a in states}
        for k in range(n):
            rows = steps[steps["step"] == k].set_index("agent")
            commands = {a: rows.loc[a, list(dyn.input_names)].to_numpy(float) for a in states}
            states = plant.step(commands)[0]
            for a in states:
                track[a].append(states[a][:3])
        out[kind] = {a: np.array(v) for a, v in track.items()}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--duration", type=float, default=0.5, help="Seconds of commands.")
    parser.add_argument("--low-level", choices=("rate", "direct"), default="rate")
    args = parser.parse_args()
    tracks = replay_commands(args.run_dir, args.duration, args.low_level)
    for agent, numerical in tracks["numerical"].items():
        gap = np.linalg.norm(tracks["mujoco"][agent] - numerical, axis=1)
        print(f"{agent}: |p_mujoco - p_numerical| [m] at each 0.1 s: {np.round(gap, 4).tolist()}")


if __name__ == "__main__":
    main()
