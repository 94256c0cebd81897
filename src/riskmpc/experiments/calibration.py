"""Does alpha mean what it says? The out-of-sample loss of every DR-CVaR constraint of a run.

The promise of the paper's constraint (eq. cvar_cons2): if the real prediction errors lie in the
Wasserstein ball, the planned position comes closer than d_min to where the neighbour really is
in at most a fraction alpha of cases, and the mean of the worst alpha share of the loss

    F = d_min - dist(z_i(k+l|k) - z_j(k+l), O_j(k+l))

is at most 0. This module measures both from a run directory, against where each neighbour
really was at k + l (its recorded state), for every certified plan of every agent, every
neighbour and every step l = 1..T that the run reached; `F_real` uses the position the robot
really reached, z_i(k+l), instead of its plan.

Most instances are far from binding, and count for nothing either way. The rates are taken
over the near-active ones: those whose nominal slack at planning time, dist(z_i(k+l|k) -
z_j(k+l|k), O_j) - d_min against the robot's own prediction of the neighbour, was below a band
(0.5 m by default). The band is a choice of the measurement, reported with it.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from riskmpc.config import ScenarioConfig
from riskmpc.geometry.polytope import yawed_box_distance
from riskmpc.records.run_dir import load_audit, load_summary, save_run

__all__ = ["calibration_instances", "calibration_table", "empirical_cvar", "near_active_of_run"]

# Nominal slack at planning time below which an instance counts as near-active [m].
DEFAULT_BAND_M = 0.5


def empirical_cvar(losses: np.ndarray, alpha: float) -> float:
    """The mean of the worst alpha share of equally weighted losses (the last one in part)."""
    values = np.sort(np.asarray(losses, float))[::-1]
    if values.size == 0:
        return math.nan
    mass = alpha * values.size  # how many of the largest values the tail holds
    whole = int(math.floor(mass))
    tail = values[:whole].sum() + (mass - whole) * (values[whole] if whole < values.size else 0)
    return float(tail / mass)


def _box_gap(relative: np.ndarray, size: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """dist(r_n, O) for offsets r_n (n, 3) from a box of `size` turned by yaws_n about z."""
    return yawed_box_distance(relative[None], np.asarray(yaws)[None], (size / 2)[None])[0]


def calibration_instances(run_dir: str | os.PathLike[str]) -> pd.DataFrame:
    """Every (agent, certified plan k, neighbour, step l) instance of a run with its losses.

    Returns:
        Columns agent, neighbour, k, l, alpha, theta, F_plan [m] (against the plan),
        F_real [m] (against where the robot really was), slack_nominal [m] (against the
        robot's own prediction of the neighbour at planning time).

    Raises:
        FileNotFoundError: the run has no audit record (`riskmpc run --no-audit`).
    """
    run = Path(run_dir)
    scenario = ScenarioConfig.model_validate(load_summary(run)["scenario"])
    sizes = {a.id: np.asarray(a.shape_size, float) for a in scenario.agents}
    steps = pd.read_parquet(run / "steps.parquet")
    positions = {
        a: g.sort_values("step")[["px", "py", "pz"]].to_numpy(float)
        for a, g in steps.groupby("agent")
    }
    yaws = {a: g.sort_values("step")["yaw"].to_numpy(float) for a, g in steps.groupby("agent")}
    frames = []
    for agent in sizes:
        audit = load_audit(run, agent)
        plans, predicted = audit["planned_positions"], audit["predicted_positions"]
        slots, ids = audit["slot_neighbour"], audit["neighbour_ids"]
        T = plans.shape[1] - 1
        for k in np.flatnonzero(audit["certified"]):
            last = min(T, len(positions[agent]) - 1 - k)  # steps the run reached
            if last < 1:
                continue
            ls = np.arange(1, last + 1)
            for slot, index in enumerate(slots[k]):
                if index < 0:
                    continue
                j = str(ids[index])
                real_j = positions[j][k + ls]
                yaw_now, yaw_then = yaws[j][k + ls], np.full(last, yaws[j][k])
                d_min = float(audit["d_min"][k])
                plan = plans[k, ls]
                frames.append(
                    pd.DataFrame(
                        {
                            "agent": agent,
                            "neighbour": j,
                            "k": k,
                            "l": ls,
                            "alpha": float(audit["alpha"][k]),
                            "theta": audit["theta"][k, slot, ls - 1],
                            "F_plan": d_min - _box_gap(plan - real_j, sizes[j], yaw_now),
                            "F_real": d_min
                            - _box_gap(positions[agent][k + ls] - real_j, sizes[j], yaw_now),
                            "slack_nominal": _box_gap(
                                plan - predicted[k, slot, ls - 1], sizes[j], yaw_then
                            )
                            - d_min,
                        }
                    )
                )
    if not frames:
        return pd.DataFrame(
            columns=["agent", "neighbour", "k", "l", "alpha", "theta", "F_plan", "F_real"]
            + ["slack_nominal"]
        )
    return pd.concat(frames, ignore_index=True)


def near_active_of_run(result, scenario: ScenarioConfig, summary: dict[str, Any]) -> pd.DataFrame:
    """The near-active instances (slack below `DEFAULT_BAND_M`) of a finished in-process run
    (`riskmpc.runner.run_scenario`'s result): its records are written to a temporary run
    directory, measured, and dropped."""
    with tempfile.TemporaryDirectory(prefix="riskmpc-instances-") as tmp:
        save_run(tmp, scenario, result.rollout, result.controllers, summary)
        instances = calibration_instances(tmp)
    return instances[instances["slack_nominal"] < DEFAULT_BAND_M].reset_index(drop=True)


def _interval(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return math.nan, math.nan
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    return float(ci.low), float(ci.high)


def calibration_table(
    instances: pd.DataFrame, band: float = DEFAULT_BAND_M, by_step: bool = True
) -> pd.DataFrame:
    """Violation rates and empirical CVaR of the near-active instances, per step l (or all).

    Args:
        instances: From `calibration_instances` (one run or several, concatenated).
        band: Near-active means slack_nominal < band [m].
        by_step: One row per l; else one row for all steps.

    Returns:
        Columns l (when by_step), alpha, n (near-active instances), violations, rate, rate_low,
        rate_high (exact 95 % interval of P(F_plan > 0)), cvar_plan_m, rate_real and
        cvar_real_m (against the realised position), promise_holds (rate <= alpha and
        cvar_plan_m <= 0).
    """
    near = instances[instances["slack_nominal"] < band]
    groups: Any = near.groupby("l") if by_step else [(None, near)]
    rows = []
    for l, group in groups:
        alpha = float(group["alpha"].iloc[0]) if len(group) else math.nan
        n = len(group)
        hits = int((group["F_plan"] > 0).sum())
        low, high = _interval(hits, n)
        cvar = empirical_cvar(group["F_plan"].to_numpy(), alpha) if n else math.nan
        row: dict[str, Any] = {} if l is None else {"l": int(l)}
        row.update(
            alpha=alpha,
            n=n,
            violations=hits,
            rate=hits / n if n else math.nan,
            rate_low=low,
            rate_high=high,
            cvar_plan_m=cvar,
            rate_real=float((group["F_real"] > 0).mean()) if n else math.nan,
            cvar_real_m=empirical_cvar(group["F_real"].to_numpy(), alpha) if n else math.nan,
        )
        row["promise_holds"] = bool(n and row["rate"] <= alpha and cvar <= 0)
        rows.append(row)
    return pd.DataFrame(rows)
