"""Figures of a saved run directory (made from files, so anything can be re-plotted)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import cast

import numpy as np
import pandas as pd

from riskmpc.plotting.errors import prediction_error_figure
from riskmpc.plotting.saving import save_figure
from riskmpc.plotting.trajectories import formation_figure_3d, trajectory_figure
from riskmpc.types import FloatArray

__all__ = ["plot_run"]


def plot_run(run_dir: str | os.PathLike[str]) -> dict[str, list[Path]]:
    """Write the trajectory (Fig. 3 / Fig. 6 style) and prediction-error (Fig. 4) figures.

    Returns:
        Figure name -> written files (PNG and SVG) inside `run_dir`.
    """
    run = Path(run_dir)
    summary = json.loads((run / "summary.json").read_text())
    scenario = summary["scenario"]
    table = pd.read_parquet(run / "steps.parquet")
    agents = {a["id"]: a for a in scenario["agents"]}
    positions, yaws, times = {}, {}, None
    for agent_id, rows in table.groupby("agent", sort=False):
        rows = rows.sort_values("step")
        positions[agent_id] = rows[["px", "py", "pz"]].to_numpy()
        yaws[agent_id] = rows["yaw"].to_numpy()
        times = rows["time_s"].to_numpy()
    goals = {a: np.asarray(agents[a]["goal"], float) for a in positions}
    sizes = {a: np.asarray(agents[a]["shape_size"], float) for a in positions}
    risk = scenario["risk"]
    title = (
        f"{scenario['name']}: {risk['mode']}, {scenario['prediction']['setting']}, "
        f"alpha={risk['alpha']}, theta={risk['theta']}"
    )
    written = {}
    obstacles = scenario.get("world", {}).get("obstacles", [])
    # `times` is None only when steps.parquet has no rows; the figures refuse that (ValueError).
    fig = trajectory_figure(
        cast(FloatArray, times), positions, sizes, yaws, goals, title=title, obstacles=obstacles
    )
    written["trajectory"] = save_figure(fig, run / "trajectory")
    if len(positions) > 2:
        written["trajectory_3d"] = save_figure(
            formation_figure_3d(
                cast(FloatArray, times), positions, goals, title=title, obstacles=obstacles
            ),
            run / "trajectory_3d",
        )
    errors = []
    for audit in sorted(run.glob("audit_*.npz")):
        with np.load(audit, allow_pickle=False) as data:
            e = data["errors"]  # (n_steps, n_neighbours, T, 3)
        if e.size:
            errors.append(e.reshape(-1, e.shape[-2], 3))
    if errors:
        stacked = np.concatenate(errors)
        if np.isfinite(stacked).any():
            fig = prediction_error_figure(
                stacked, scenario["mpc"]["dt"], title=f"{scenario['name']}: prediction errors"
            )
            written["prediction_errors"] = save_figure(fig, run / "prediction_errors")
    return written
