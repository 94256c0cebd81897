"""Tables behind the paper's figures, computed from audit records, sweep rows and bench grids."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from riskmpc.types import ExitStatus

__all__ = ["aggregate_runs", "error_statistics", "scaling_table", "timing_table"]


def error_statistics(errors: np.ndarray, dt: float) -> pd.DataFrame:
    """Per horizon step l, the mean and population std of each error component and of the norm.

    Args:
        errors: q-step prediction errors, shape (n_records, T, 3) [m], NaN where none exists
            (the audit's `errors` arrays of every agent and neighbour, stacked).
        dt: Sampling time [s], for the look-ahead column.

    Returns:
        T rows: l, lookahead_s, n (records with an error at l), mean/std of x, y, z and norm [m]
        (NaN where n is 0).
    """
    values = np.asarray(errors, dtype=float)
    if values.ndim != 3 or values.shape[2] != 3:
        raise ValueError(f"errors: expected shape (n_records, T, 3), got {values.shape}")
    norm = np.linalg.norm(values, axis=2)
    table: dict[str, Any] = {"l": np.arange(1, values.shape[1] + 1)}
    table["lookahead_s"] = table["l"] * dt
    table["n"] = np.isfinite(norm).sum(axis=0)
    for name, column in (("x", values[..., 0]), ("y", values[..., 1]), ("z", values[..., 2])):
        table[f"mean_{name}_m"], table[f"std_{name}_m"] = _column_stats(column)
    table["mean_norm_m"], table["std_norm_m"] = _column_stats(norm)
    return pd.DataFrame(table)


def _column_stats(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Written out so that steps without any error give NaN rather than a warning.
    finite = np.isfinite(values)
    count = finite.sum(axis=0)
    safe = np.maximum(count, 1)
    mean = np.where(finite, values, 0.0).sum(axis=0) / safe
    var = np.where(finite, (values - mean) ** 2, 0.0).sum(axis=0) / safe
    return np.where(count > 0, mean, np.nan), np.where(count > 0, np.sqrt(var), np.nan)


def aggregate_runs(frame: pd.DataFrame, by: Mapping[str, str]) -> pd.DataFrame:
    """One row per grid point of a sweep's results: counts, collision share, mean distances.

    Args:
        frame: Sweep rows (see `riskmpc.experiments.execute`).
        by: Result column -> name in the output, e.g. {"risk.alpha": "alpha"}.

    Returns:
        Columns: the `by` names, runs, failed (rows with an error), collisions, unstable (runs
        a physics plant ended with exit status "unstable"; their metrics cover the run up to
        the instability), collision_pct
        (of the finished runs, in [0, 100]), collision_ci_low_pct and collision_ci_high_pct
        (exact Clopper-Pearson 95 % interval of that share), mean_/std_min_point_to_shape_m and
        mean_/std_min_center_distance_m over the finished runs (a collision counts with its
        distance, 0 point-to-shape), mean_fallbacks. Sorted by the `by` columns.
    """
    missing = [c for c in by if c not in frame.columns]
    if missing:
        raise ValueError(f"frame: missing columns {missing}")
    rows = []
    for values, group in frame.groupby(list(by), sort=True, dropna=False):
        done = group[group["error"].isna()]
        n = len(done)
        collisions = int(done["collision"].astype(bool).sum())
        row = dict(zip(by.values(), values, strict=True))
        row.update(runs=len(group), failed=len(group) - n, collisions=collisions)
        status = done["exit_status"] if "exit_status" in done else pd.Series(dtype=str)
        row["unstable"] = int((status == ExitStatus.UNSTABLE.value).sum())
        row["collision_pct"] = 100.0 * collisions / n if n else np.nan
        row["collision_ci_low_pct"], row["collision_ci_high_pct"] = _share_interval(collisions, n)
        for metric in ("min_point_to_shape_m", "min_center_distance_m"):
            row[f"mean_{metric}"] = done[metric].mean() if n else np.nan
            row[f"std_{metric}"] = done[metric].std(ddof=0) if n else np.nan
        row["mean_fallbacks"] = done["fallbacks"].mean() if n else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def _share_interval(k: int, n: int) -> tuple[float, float]:
    """Exact (Clopper-Pearson) 95 % confidence interval of a share of k in n, in percent."""
    if n == 0:
        return np.nan, np.nan
    interval = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    return 100.0 * interval.low, 100.0 * interval.high


def timing_table(grid: Mapping[str, Any]) -> pd.DataFrame:
    """One row per (T, N_s) cell of a `riskmpc.bench.benchmarks.bench_grid` result, beside
    paper Table II.

    Returns:
        Columns horizon, n_samples, median_ms, p95_ms, mean_ms, std_ms (our closed-loop
        solves, both agents), median_iterations, solved_share (in [0, 1]), n_solves,
        paper_mean_ms and paper_std_ms (NaN where Table II has no such cell).
    """
    rows = []
    for cell in grid["cells"]:
        ours, paper = cell["paths"]["riskmpc"], cell.get("paper_table_ii_ms") or {}
        rows.append(
            {
                "horizon": cell["horizon"],
                "n_samples": cell["n_samples"],
                **{k: ours[k] for k in ("median_ms", "p95_ms", "mean_ms", "std_ms")},
                "median_iterations": ours["median_iterations"],
                "solved_share": ours["success_share"],
                "n_solves": ours["n_solves"],
                "paper_mean_ms": float(paper.get("mean", np.nan)),
                "paper_std_ms": float(paper.get("std", np.nan)),
            }
        )
    return pd.DataFrame(rows)


def baselines_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (case, method, sigma) of the baselines experiment's runs.

    Args:
        frame: Sweep rows with the column `case` added to those of
            `riskmpc.experiments.execute`.

    Returns:
        The columns of `aggregate_runs` by case, method (risk.mode) and sigma, and: success
        (runs with every goal reached, no collision, no error), min_point_to_shape_m (the
        closest approach over the runs), time_to_all_goals_s (median over the runs where every
        robot arrived), path_ratio (mean), solve_p50_ms (median of the runs' medians),
        certified_pct (mean; for ORCA a measurement: its plans checked against DR-CVaR with
        theta = 0), braking_pct (mean), and the out-of-sample calibration of the certified
        plans (`riskmpc.experiments.calibration`) where the runs measured it: near_active
        (constraint instances within 0.5 m of binding at planning time, summed over the runs),
        violation_pct (the share of them whose planned position came closer than d_min to
        where the neighbour really was; alpha = 10 % is the DR-CVaR promise) and its exact
        95 % interval violation_low_pct / violation_high_pct.
    """
    by = {"case": "case", "risk.mode": "method", "noise.observation_std": "sigma"}
    table = aggregate_runs(frame, by)
    extra = []
    for _, group in frame.groupby(list(by), sort=True, dropna=False):
        done = group[group["error"].isna()]
        arrived = done["goals_reached"] == done["agents"]
        collided = done["collision"].fillna(False).astype(bool)
        extra.append(
            {
                "success": int((arrived & ~collided).sum()),
                "min_point_to_shape_m": done["min_point_to_shape_m"].min(),
                "time_to_all_goals_s": done.loc[arrived, "time_to_goal_s"].median(),
                "path_ratio": done["path_ratio_mean"].mean(),
                "solve_p50_ms": done["solve_time_median_ms"].median(),
                "certified_pct": 100.0 * done["certified_share"].mean(),
                "braking_pct": 100.0 * done["braking_share"].mean(),
                **_violations(done),
            }
        )
    return pd.concat([table, pd.DataFrame(extra)], axis=1)


def _violations(runs: pd.DataFrame) -> dict[str, float]:
    """near_active, violation_pct and its interval over runs with `near_active` and
    `violations` (`riskmpc.experiments.sweep.keep_instances`); NaN where not measured."""
    if "near_active" not in runs or runs["near_active"].isna().all():
        return dict.fromkeys(_VIOLATION_COLUMNS, np.nan)
    n, k = int(runs["near_active"].sum()), int(runs["violations"].sum())
    low, high = _share_interval(k, n)
    return dict(
        zip(_VIOLATION_COLUMNS, (n, 100.0 * k / n if n else np.nan, low, high), strict=True)
    )


_VIOLATION_COLUMNS = ("near_active", "violation_pct", "violation_low_pct", "violation_high_pct")


def scaling_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (kind, agents, pillars, setting) of the scaling experiment's runs.

    Args:
        frame: Sweep rows with the columns `kind` ("circle" or "forest"), `pillars` and
            `prediction.setting` added to those of `riskmpc.experiments.execute`.

    Returns:
        Columns kind, agents, pillars, setting, runs, errors (runs that ended in an error),
        success (runs with every goal reached, no collision and no error), collisions (runs),
        goals_pct (agents at their goals, of all agents of all runs), min_robot_m (the closest
        point-to-shape approach of two robots over the runs), min_obstacle_m (of a robot's
        centre to a pillar), time_to_all_goals_s (mean over the runs where every robot
        arrived), path_ratio (mean), certified_pct (mean) and certified_min_pct (the lowest
        run), braking_pct (mean), deadlocked (agents, summed over runs), solve_p50_ms (median
        of the runs' medians), solve_p99_ms and solve_max_ms (largest over the runs),
        budget_overrun_max_ms, qp_time_max_ms (the longest QP over the runs),
        over_budget_plus_qp (periods beyond the budget plus their longest QP, summed; NaN in
        sweeps from before it was recorded), min_altitude_m (lowest at any plant step),
        max_tilt_rad, wall_time_s (mean). Sorted by kind, agents, pillars, setting.
    """
    by = {"kind": "kind", "agents": "agents", "pillars": "pillars", "prediction.setting": "setting"}
    missing = [c for c in by if c not in frame.columns]
    if missing:
        raise ValueError(f"frame: missing columns {missing}")
    rows = []
    for values, group in frame.groupby(list(by), sort=True, dropna=False):
        errors = group["error"].notna()
        collided = group["collision"].fillna(False).astype(bool)
        arrived = group["goals_reached"] == group["agents"]
        row = dict(zip(by.values(), values, strict=True))
        row.update(
            runs=len(group),
            errors=int(errors.sum()),
            success=int((arrived & ~collided & ~errors).sum()),
            collisions=int(collided.sum()),
            goals_pct=100.0 * group["goals_reached"].sum() / group["agents"].sum(),
            min_robot_m=group["min_point_to_shape_m"].min(),
            min_obstacle_m=group["min_obstacle_distance_m"].min(),
            time_to_all_goals_s=group.loc[arrived, "time_to_goal_s"].mean(),
            path_ratio=group["path_ratio_mean"].mean(),
            certified_pct=100.0 * group["certified_share"].mean(),
            certified_min_pct=100.0 * group["certified_share"].min(),
            braking_pct=100.0 * group["braking_share"].mean(),
            deadlocked=int(group["deadlocked_agents"].fillna(0).sum()),
            solve_p50_ms=group["solve_time_median_ms"].median(),
            solve_p99_ms=group["solve_time_p99_ms"].max(),
            solve_max_ms=group["solve_time_max_ms"].max(),
            budget_overrun_max_ms=group["budget_overrun_max_ms"].max(),
            qp_time_max_ms=group.get("qp_time_max_ms", pd.Series(np.nan)).max(),
            over_budget_plus_qp=group.get("over_budget_plus_qp", pd.Series(np.nan)).sum(
                min_count=1
            ),
            min_altitude_m=group["min_altitude_plant_m"].min(),
            max_tilt_rad=group["max_tilt_rad"].max(),
            wall_time_s=group["wall_time_s"].mean(),
        )
        rows.append(row)
    return pd.DataFrame(rows)


def realtime_table(frame: pd.DataFrame, floor_bound_m: float) -> pd.DataFrame:
    """One row per real-time factor of the realtime experiment's runs (over Zenoh).

    Args:
        frame: Sweep rows of `riskmpc.experiments.execute` with runtime "zenoh" (the
            `RUNTIME_COLUMNS` filled) and the column `sim.real_time_factor`.
        floor_bound_m: z_floor + clearance of the runs [m].

    Returns:
        Columns rtf, runs, errors, success (every goal, no collision, no error), collisions,
        min_robot_m (closest point-to-shape approach over the runs) and min_robot_median_m
        (median of the runs' closest), min_altitude_m (lowest at any plant step), below_floor
        (runs whose lowest altitude was under the floor bound minus 1 cm), time_to_all_goals_s
        (median over the runs where every robot arrived), certified_pct (mean) and
        certified_min_pct, deadline_misses_per_agent_max (the most of one agent in any run),
        deadline_misses_median (all agents' of a run, median over the runs), world_max_lag_s,
        latency_p99_ms (largest of the runs' p99), solve_p50_ms (median of the runs' medians).
    """
    required = ["sim.real_time_factor", "deadline_misses", "scenario"]
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise ValueError(f"frame: missing columns {missing}")
    rows = []
    for rtf, group in frame.groupby("sim.real_time_factor", sort=True):
        errors = group["error"].notna()
        collided = group["collision"].fillna(False).astype(bool)
        arrived = group["goals_reached"] == group["agents"]
        lowest = group["min_altitude_plant_m"]
        rows.append(
            {
                "rtf": float(rtf),
                "runs": len(group),
                "errors": int(errors.sum()),
                "success": int((arrived & ~collided & ~errors).sum()),
                "collisions": int(collided.sum()),
                "min_robot_m": group["min_point_to_shape_m"].min(),
                "min_robot_median_m": group["min_point_to_shape_m"].median(),
                "min_altitude_m": lowest.min(),
                "below_floor": int((lowest < floor_bound_m - 0.01).sum()),
                "time_to_all_goals_s": group.loc[arrived, "time_to_goal_s"].median(),
                "certified_pct": 100.0 * group["certified_share"].mean(),
                "certified_min_pct": 100.0 * group["certified_share"].min(),
                "deadline_misses_per_agent_max": group["deadline_misses_max"].max(),
                "deadline_misses_median": group["deadline_misses"].median(),
                "world_max_lag_s": group["world_max_lag_s"].max(),
                "latency_p99_ms": group["latency_p99_ms"].max(),
                "solve_p50_ms": group["solve_time_median_ms"].median(),
            }
        )
    return pd.DataFrame(rows)
