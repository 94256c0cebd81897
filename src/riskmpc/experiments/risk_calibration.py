"""The calibration experiment: does alpha mean what it says, across alpha, theta and noise?

For each point of alpha x theta x error distribution, on the crossing and the 8-robot circle,
every run keeps its near-active constraint instances (`riskmpc.experiments.calibration`: the
out-of-sample loss F = d_min - dist(z_i(k+l|k) - z_j(k+l), O_j) of each certified plan against
where the neighbour really was, over the instances whose nominal slack at planning time was
below 0.5 m). The seeds of a point are pooled. It writes into `out_dir/calibration/`:

- `instances/<run_id>.parquet`: every run's near-active instances;
- `calibration.csv`: per point, the violation rate P(F > 0) with its exact 95 % interval, the
  empirical CVaR_alpha(F) with a bootstrap 95 % interval, whether the promise (rate <= alpha and
  CVaR <= 0) holds, and the runs' collisions, closest approach and time to all goals;
- `calibration_by_step.csv`: the same per step l;
- `smallest_theta.csv`: per scenario, noise and alpha, the smallest theta of the grid whose
  interval lies below alpha (the promise holds at 95 % confidence), if any;
- figures `calibration_curves` (nominal alpha against the measured rate, one line per theta,
  a panel per scenario and noise) and `rate_by_step`;
- `calibrated.csv`: the calibrated radius (`riskmpc.calibrated`) carried over a chain of runs,
  each against fixed theta (`calibrated_chain`).

The runs take a large time budget (`mpc.time_budget_s` = 10 s), so that their numbers do not
depend on the machine's load.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from riskmpc.atomic import atomic_write
from riskmpc.config import load_scenario
from riskmpc.experiments.calibration import (
    calibration_table,
    empirical_cvar,
    near_active_of_run,
)
from riskmpc.experiments.sweep import Pool, RunSpec, expand_grid
from riskmpc.experiments.workspace import Workspace, seed_count, sweep_results
from riskmpc.generators import circle_scenario, scenario_yaml
from riskmpc.plotting import save_figure
from riskmpc.plotting.sweeps import calibration_curves_figure, rate_by_step_figure
from riskmpc.records.metrics import summarize
from riskmpc.runtime.lockstep import run_scenario

__all__ = ["ALPHAS", "NOISES", "THETAS", "calibrated_chain", "calibration"]

ALPHAS = (0.05, 0.1, 0.2, 0.3, 0.5)
THETAS = (0.0, 1e-3, 1e-2, 0.1)
# The error distributions: the prediction and perception noise of `--noise 0.1` (the paper's
# Gaussian), its heavy-tailed and biased versions, a shift of its std during the run, and none
# (the errors are the robots' own).
NOISES: dict[str, dict[str, Any]] = {
    "none": {},
    "gaussian": {"noise.prediction_std": 0.1, "noise.observation_std": 0.1},
    "student_t": {
        "noise.prediction_std": 0.1,
        "noise.observation_std": 0.1,
        "noise.distribution": "student_t",
    },
    "biased": {
        "noise.prediction_std": 0.1,
        "noise.observation_std": 0.1,
        "noise.prediction_bias": [0.1, 0.1, 0.0],
    },
    # sigma steps from 0.1 to 0.3 m at 2 s: after the error bank has filled (N_s = 10 periods)
    # and before the robots meet, so that the plans of the encounter use errors learned at 0.1.
    "shift": {
        "noise.prediction_std": 0.1,
        "noise.observation_std": 0.1,
        "noise.shift_at_s": 2.0,
        "noise.shift_factor": 3.0,
    },
}
_RUNS: dict[str, Any] = {"mpc.time_budget_s": 10.0}
_QUICK: dict[str, Any] = {
    "model.kind": "double_integrator",
    "mpc.horizon": 10,
    "risk.n_samples": 5,
    "sim.t_final": 12.0,
}
_BOOTSTRAP = 400  # resamples of the CVaR's interval
_COLUMNS = ["run_id", "agent", "neighbour", "k", "l", "alpha", "theta", "F_plan", "F_real"] + [
    "slack_nominal"
]


def _cvar_interval(losses: np.ndarray, alpha: float, rng: np.random.Generator) -> tuple:
    """A percentile bootstrap 95 % interval of the empirical CVaR_alpha."""
    if losses.size < 2:
        return math.nan, math.nan
    draws = rng.choice(losses, size=(_BOOTSTRAP, losses.size))
    values = [empirical_cvar(d, alpha) for d in draws]
    low, high = np.percentile(values, [2.5, 97.5])
    return float(low), float(high)


def _points(frame: pd.DataFrame, instances: pd.DataFrame, by_step: bool) -> pd.DataFrame:
    """One row per (scenario, noise, alpha, theta) (and l): the pooled measurement."""
    rng = np.random.default_rng(0)
    rows = []
    keys = ["scenario_kind", "noise", "risk.alpha", "risk.theta"]
    for point, runs in frame.groupby(keys, sort=True):
        near = instances[instances["run_id"].isin(runs["run_id"])]
        # The instances kept are the near-active ones already (`keep_instances`).
        table = calibration_table(near, band=math.inf, by_step=by_step)
        if table.empty and not by_step:  # no near-active instance at this point
            table = pd.DataFrame([{"n": 0, "violations": 0, "rate": math.nan}])
        for _, row in table.iterrows():
            out = dict(zip(["scenario", "noise", "alpha", "theta"], point, strict=True))
            if by_step:
                out["l"] = int(row["l"])
            else:
                low, high = _cvar_interval(near["F_plan"].to_numpy(), out["alpha"], rng)
            out.update(
                n=int(row["n"]),
                violations=int(row["violations"]),
                rate=row["rate"],
                rate_low=row.get("rate_low", math.nan),
                rate_high=row.get("rate_high", math.nan),
                cvar_m=row.get("cvar_plan_m", math.nan),
            )
            if not by_step:
                out.update(
                    cvar_low_m=low,
                    cvar_high_m=high,
                    promise_holds=bool(out["n"] and out["rate"] <= out["alpha"])
                    and bool(out["cvar_m"] <= 0),
                    rate_real=row.get("rate_real", math.nan),
                    runs=len(runs),
                    collisions=int(runs["collision"].fillna(False).astype(bool).sum()),
                    errors=int(runs["error"].notna().sum()),
                    min_distance_m=float(runs["min_point_to_shape_m"].min()),
                    time_to_goal_s=float(runs["time_to_goal_s"].mean()),
                )
            rows.append(out)
    return pd.DataFrame(rows)


def _smallest_theta(points: pd.DataFrame) -> pd.DataFrame:
    """Per scenario, noise and alpha: the smallest theta whose 95 % interval is below alpha."""
    rows = []
    for (scenario, noise, alpha), group in points.groupby(["scenario", "noise", "alpha"]):
        holding = group[(group["n"] > 0) & (group["rate_high"] <= alpha)].sort_values("theta")
        rows.append(
            {
                "scenario": scenario,
                "noise": noise,
                "alpha": alpha,
                "smallest_theta": float(holding["theta"].iloc[0]) if len(holding) else math.nan,
            }
        )
    return pd.DataFrame(rows)


def _chain_row(near: pd.DataFrame, summary: dict[str, Any], horizon: int) -> dict[str, Any]:
    far = near[near["l"] > horizon // 2]
    alpha = float(near["alpha"].iloc[0]) if len(near) else math.nan
    return {
        "n": len(near),
        "rate": float((near["F_plan"] > 0).mean()) if len(near) else math.nan,
        "n_far": len(far),
        "rate_far": float((far["F_plan"] > 0).mean()) if len(far) else math.nan,
        "cvar_m": empirical_cvar(near["F_plan"].to_numpy(), alpha) if len(near) else math.nan,
        "collision": bool(summary["collision"]),
        "min_distance_m": float(summary["min_point_to_shape_m"]),
        "time_to_goal_s": summary["time_to_all_goals_s"],
    }


def calibrated_chain(
    scenario_path: Path, noise: str, runs: int, base: Mapping[str, Any], progress=None
) -> pd.DataFrame:
    """The calibrated radius carried over `runs` runs (seeds 0..runs-1), against fixed theta.

    Each adaptive run starts from the mean theta_l the previous one ended with
    (`risk.calibration_start`), so that the robots' own earlier encounters calibrate the next
    one; the fixed-theta run of the same seed is the comparison. Rows: method (fixed or
    calibrated), seed, the near-active rate over all steps and over l > T / 2, the CVaR, the
    outcome, and the mean theta_l over l > T / 2 the run started with.
    """
    rows, start = [], None
    for seed in range(runs):
        for method in ("fixed", "calibrated"):
            overrides = {**base, **NOISES[noise], "seed": seed}
            if method == "calibrated":
                overrides["risk.calibration"] = "adaptive"
                if start is not None:
                    overrides["risk.calibration_start"] = start
            scenario = load_scenario(scenario_path, overrides)
            result = run_scenario(scenario)
            summary = summarize(result.rollout)
            near = near_active_of_run(result, scenario, summary)
            T = scenario.mpc.horizon
            theta = np.asarray(
                start if method == "calibrated" and start else [scenario.risk.theta] * T
            )
            rows.append(
                {
                    "noise": noise,
                    "method": method,
                    "seed": seed,
                    **_chain_row(near, summary, T),
                    "theta_far_start": float(theta[T // 2 :].mean()),
                }
            )
            if method == "calibrated":
                start = summary["calibrated_theta_mean"]
            if progress is not None:
                progress()
    return pd.DataFrame(rows)


def calibration(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    *,
    scenarios_dir: str | Path | None = None,
    command: str | None = None,
    progress: bool = True,
    settings: Mapping[str, Any] | None = None,
    seeds: int | None = None,
    alphas: Sequence[float] | None = None,
    thetas: Sequence[float] | None = None,
    noises: Sequence[str] | None = None,
    chain: int | None = None,
) -> dict[str, Any]:
    """The grid alpha x theta x noise on the crossing and the 8-robot circle, pooled over seeds.

    Full: `ALPHAS` x `THETAS` x `NOISES`, quadrotors with the shipped defaults, 20 seeds. Quick:
    the double integrator at T = 10 on the crossing and a 4-robot circle, alpha in {0.1, 0.3},
    theta 0.001, no noise and Student-t noise, one seed.

    Args:
        out_dir, scenarios_dir, command, progress, pool: As in `riskmpc.experiments.paper`.
        quick: The quick version above.
        settings: Settings for every run (section.field -> value), over the experiment's own.
        seeds: Seeds per point (0 .. seeds-1); default 20, or 1 when quick.
        alphas, thetas: The grid's values (default as above).
        noises: Names from `NOISES` (default all; quick: none and student_t).
        chain: Runs of the calibrated radius carried over (`calibrated_chain`, alpha = 0.1,
            noises none and gaussian, each against fixed theta; default 5, quick 2; 0: none).

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "calibration",
        "Does alpha mean what it says? Out-of-sample violation rates and CVaR",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    seeds = seed_count(seeds, 1 if quick else 20)
    alphas = list(alphas or ((0.1, 0.3) if quick else ALPHAS))
    thetas = list(thetas if thetas is not None else ((1e-3,) if quick else THETAS))
    noises = list(noises or (("none", "student_t") if quick else NOISES))
    unknown = sorted(set(noises) - set(NOISES))
    if unknown:
        raise ValueError(f"noises: unknown {unknown} (allowed: {sorted(NOISES)})")
    base = {**_RUNS, **(_QUICK if quick else {}), **(settings or {})}
    circle = circle_scenario(4 if quick else 8, radius=4.0 if quick else None)
    circle_path = ws.folder / f"{circle['name']}.yaml"
    text = scenario_yaml(circle)
    atomic_write(circle_path, lambda p: p.write_text(text))
    scenarios = {"crossing": ws.scenario("crossing"), "circle": circle_path}
    instances_dir = ws.folder / "instances"
    specs: list[RunSpec] = []
    kinds: dict[str, tuple[str, str]] = {}
    for kind, path in scenarios.items():
        for noise in noises:
            grid = {"risk.alpha": alphas, "risk.theta": thetas}
            for spec in expand_grid(path, grid, seeds, {**base, **NOISES[noise]}):
                # The noise's name is part of the id (two noises may share their overrides).
                spec = RunSpec(
                    f"{spec.run_id}-{noise}",
                    spec.scenario_path,
                    spec.overrides,
                    spec.seed,
                    str(instances_dir),
                )
                kinds[spec.run_id] = (kind, noise)
                specs.append(spec)
    frame = ws.sweep(specs, pool)
    frame["scenario_kind"] = [kinds[r][0] for r in frame["run_id"]]
    frame["noise"] = [kinds[r][1] for r in frame["run_id"]]
    files = [instances_dir / f"{r}.parquet" for r in frame["run_id"]]
    instances = pd.concat(
        [pd.read_parquet(f) for f in files if f.exists()] or [pd.DataFrame(columns=_COLUMNS)],
        ignore_index=True,
    )
    chain = (2 if quick else 5) if chain is None else chain
    chained = [
        calibrated_chain(path, noise, chain, {**base, "risk.alpha": 0.1}).assign(scenario=kind)
        for kind, path in scenarios.items()
        for noise in ("none", "gaussian")
        if chain > 0 and noise in noises
    ]
    points = _points(frame, instances, by_step=False)
    steps = _points(frame, instances, by_step=True)
    smallest = _smallest_theta(points)
    tables = {
        "calibration": ws.write_csv(points, "calibration.csv"),
        "calibration_by_step": ws.write_csv(steps, "calibration_by_step.csv"),
        "smallest_theta": ws.write_csv(smallest, "smallest_theta.csv"),
    }
    if chained:
        tables["calibrated"] = ws.write_csv(pd.concat(chained, ignore_index=True), "calibrated.csv")
    figures = {
        "calibration_curves": save_figure(
            calibration_curves_figure(points), ws.folder / "calibration_curves"
        ),
        "rate_by_step": save_figure(rate_by_step_figure(steps), ws.folder / "rate_by_step"),
    }
    parameters = {
        "scenarios": {k: p.name for k, p in scenarios.items()},
        "alphas": alphas,
        "thetas": thetas,
        "noises": {n: NOISES[n] for n in noises},
        "seeds": seeds,
        "band_m": 0.5,
        "chain": chain,
        "overrides": base,
    }
    return ws.finish(parameters, figures, tables, sweep_results(frame))
