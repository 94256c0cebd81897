"""The paper's five experiments, one function each: runs, figures, and the numbers behind them.

Every experiment writes into `out_dir/<name>/`:

    experiment.json   name, command line, parameters, wall time, versions, the files below
    *.csv             the numbers behind each figure
    *.png, *.svg      the figures
    results.parquet   sweeps only: one row per run; re-running the experiment resumes it
    run/              single runs only: a run directory as `riskmpc run` writes it
    bench.json        timing only: the full `riskmpc.bench.benchmarks.bench_grid` result

Every function has the signature `(out_dir, quick=False, pool=None, *, scenarios_dir=None,
command=None, progress=True) -> dict` and returns the content of its experiment.json plus
`out_dir`. `quick=True` runs a small version (double integrator, short horizon, two seeds)
that checks the pipeline end to end in well under a minute each; its numbers are not the
paper's.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from riskmpc.atomic import atomic_write
from riskmpc.bench.benchmarks import bench_grid
from riskmpc.config import load_scenario
from riskmpc.experiments.sweep import Pool, expand_grid
from riskmpc.experiments.tables import aggregate_runs, error_statistics, timing_table
from riskmpc.experiments.workspace import Workspace, run_metrics, seed_count, sweep_results
from riskmpc.plotting import plot_run, save_figure
from riskmpc.plotting.sweeps import (
    alpha_theta_figure,
    noise_collision_figure,
    noise_distance_figure,
    timing_figure,
)
from riskmpc.records.run_dir import load_audit

__all__ = [
    "EXPERIMENTS",
    "QUICK_CROSSING",
    "alpha_theta",
    "formation6",
    "noise",
    "prediction_errors",
    "timing",
]

# The quick crossing: a double integrator at T = 10 takes 3-5 s per run; shorter horizons
# become infeasible near the encounter. It arrives after about 7 s; the time limit bounds the
# cost of a run that stalls in front of the other robot.
QUICK_CROSSING: dict[str, Any] = {
    "model.kind": "double_integrator",
    "mpc.horizon": 10,
    "risk.n_samples": 5,
    "sim.t_final": 12.0,
}
# Observation noise of the alpha-theta sweep: small, so that seeds differ (paper: 50 runs).
_ALPHA_THETA_NOISE_STD = 0.05
# Experiment 4's methods as (risk.mode, prediction.setting).
_METHODS = (
    ("deterministic", "distributed"),
    ("deterministic", "decentralized"),
    ("drcvar", "distributed"),
    ("drcvar", "decentralized"),
)
_METHOD_LABELS = {"drcvar": "DR-CVaR", "deterministic": "deterministic"}


def prediction_errors(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    *,
    scenarios_dir: str | Path | None = None,
    command: str | None = None,
    progress: bool = True,
    settings: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Experiment 1: one crossing run; trajectory (Fig. 3) and prediction errors (Fig. 4).

    Distributed setting, alpha = 0.1, theta = 0.001. The table has, per horizon step l, the
    mean and std of each component and of the norm of the q-step errors of every agent.

    Args:
        out_dir: Parent folder; the experiment writes `out_dir/prediction-errors/`.
        quick: The double-integrator crossing at T = 10, N_s = 5 instead of the quadrotor.
        pool: Unused (one run, in this process); accepted so that all experiments share
            one signature.
        scenarios_dir: Folder with crossing.yaml and formation6.yaml; default ./scenarios,
            else the source tree's.
        command: Command line recorded in experiment.json; default the equivalent
            `riskmpc experiment` call.
        progress: Show a progress bar on stderr (only when it is a terminal).
        settings: Settings for every run (section.field -> value, as `--set`), applied over
            the experiment's own; e.g. {"sim.plant": "mujoco"} runs it in physics.

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "prediction-errors",
        "Prediction errors per horizon step (Figs. 3, 4)",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    overrides = {"prediction.setting": "distributed", "risk.alpha": 0.1, "risk.theta": 0.001}
    overrides.update({**(QUICK_CROSSING if quick else {}), **(settings or {})})
    scenario = load_scenario(ws.scenario("crossing"), overrides)
    run_dir, summary = ws.single_run(scenario)
    figures = plot_run(run_dir)
    errors = []
    for agent in summary["agents"]:
        e = load_audit(run_dir, agent)["errors"]  # (K, J, T, 3)
        errors.append(e.reshape(-1, e.shape[-2], 3))
    stats = error_statistics(np.concatenate(errors), scenario.mpc.dt)
    tables = {"prediction_errors": ws.write_csv(stats, "prediction_errors.csv")}
    parameters = {"scenario": "crossing", "overrides": overrides}
    return ws.finish(parameters, figures, tables, run_metrics(summary))


def alpha_theta(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    *,
    scenarios_dir: str | Path | None = None,
    command: str | None = None,
    progress: bool = True,
    settings: Mapping[str, Any] | None = None,
    seeds: int | None = None,
) -> dict[str, Any]:
    """Experiment 2: average minimum distance versus alpha for several theta (Fig. 5).

    Full: alpha in {0.05, 0.1, 0.2, 0.3, 0.5} x theta in {0.001, 0.01, 0.05} x 50 seeds on
    the quadrotor crossing (distributed); quick: alpha in {0.05, 0.3} x theta in
    {0.001, 0.01} x 2 seeds on the quick crossing. Every run has observation noise of std
    0.05 m so that seeds differ. The table has one row per (alpha, theta).

    Args:
        out_dir, quick, scenarios_dir, command, progress, settings: As in `prediction_errors`.
        pool: Runs the sweep; default a local process pool with one worker per core.
        seeds: Seeds per point (0 .. seeds-1); default 50, or 2 when quick. A smaller count
            is a prefix of the full sweep: re-running with more seeds only adds runs.

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "alpha-theta",
        "Minimum distance versus alpha and theta (Fig. 5)",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    alphas = [0.05, 0.3] if quick else [0.05, 0.1, 0.2, 0.3, 0.5]
    thetas = [0.001, 0.01] if quick else [0.001, 0.01, 0.05]
    seeds = seed_count(seeds, 2 if quick else 50)
    base = {"noise.observation_std": _ALPHA_THETA_NOISE_STD, "prediction.setting": "distributed"}
    base.update({**(QUICK_CROSSING if quick else {}), **(settings or {})})
    grid = {"risk.alpha": alphas, "risk.theta": thetas}
    frame = ws.sweep(expand_grid(ws.scenario("crossing"), grid, seeds, base), pool)
    table = aggregate_runs(frame, {"risk.alpha": "alpha", "risk.theta": "theta"})
    fig = alpha_theta_figure(table, title=f"Average minimum distance over {seeds} seeds")
    figures = {"alpha_theta": save_figure(fig, ws.folder / "alpha_theta")}
    tables = {"alpha_theta": ws.write_csv(table, "alpha_theta.csv")}
    parameters = {"scenario": "crossing", "grid": grid, "seeds": seeds, "overrides": base}
    return ws.finish(parameters, figures, tables, sweep_results(frame))


def formation6(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    *,
    scenarios_dir: str | Path | None = None,
    command: str | None = None,
    progress: bool = True,
    settings: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Experiment 3: six agents swap sides of a rectangle (Fig. 6), on the numerical simulator.

    Full: scenarios/formation6.yaml as it is (quadrotors, T = 20, N_s = 10, about 2 min).
    Quick: the double integrator at T = 10, N_s = 5 for 6 s of simulated time (the quadrotor
    at those settings takes about 80 s of wall time). The table has one row per agent.

    Args:
        out_dir, quick, scenarios_dir, command, progress, settings: As in `prediction_errors`.
        pool: Unused (one run, in this process).

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "formation6",
        "Six-agent formation swap (Fig. 6)",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    overrides: dict[str, Any] = {}
    if quick:
        overrides = {
            "model.kind": "double_integrator",
            "mpc.horizon": 10,
            "risk.n_samples": 5,
            "sim.t_final": 12.0,
            # No wall-clock cut: the quick run must not depend on how busy the machine is.
            "mpc.time_budget_s": 10.0,
        }
    overrides.update(settings or {})
    run_dir, summary = ws.single_run(load_scenario(ws.scenario("formation6"), overrides))
    figures = plot_run(run_dir)
    agents = [
        {
            "agent": agent,
            "time_to_goal_s": a["time_to_goal_s"],
            "path_length_m": a["path_length_m"],
            "fallbacks": a["fallbacks"],
            "solve_median_ms": a["solve_time"]["median_ms"],
            "solve_p95_ms": a["solve_time"]["p95_ms"],
        }
        for agent, a in summary["agents"].items()
    ]
    tables = {"agents": ws.write_csv(pd.DataFrame(agents), "agents.csv")}
    parameters = {"scenario": "formation6", "overrides": overrides}
    return ws.finish(parameters, figures, tables, run_metrics(summary))


def noise(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    *,
    scenarios_dir: str | Path | None = None,
    command: str | None = None,
    progress: bool = True,
    settings: Mapping[str, Any] | None = None,
    seeds: int | None = None,
    sigmas: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Experiment 4: collisions and minimum distance versus noise std, four methods (Figs. 7-8).

    Methods: deterministic and DR-CVaR MPC, each distributed and decentralized; alpha = 0.05,
    theta = 0.001. The noise std sigma [m] is applied both to the perceived states of the
    others and to the predictions. Full: sigma in {0, 0.05, 0.1, 0.2, 0.3} x 50 seeds on the
    quadrotor crossing; quick: sigma in {0, 0.3} x 2 seeds on the quick crossing. The table
    has one row per (method, sigma).

    Args:
        out_dir, quick, scenarios_dir, command, progress, settings: As in `prediction_errors`.
        pool: Runs the sweep; default a local process pool with one worker per core.
        seeds: Seeds per point (0 .. seeds-1); default 50, or 2 when quick. A smaller count
            is a prefix of the full sweep: re-running with more seeds only adds runs.
        sigmas: The noise stds [m]; default as above.

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "noise",
        "Collisions and minimum distance versus noise (Figs. 7, 8)",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    if sigmas is None:
        sigmas = [0.0, 0.3] if quick else [0.0, 0.05, 0.1, 0.2, 0.3]
    sigmas = [float(v) for v in sigmas]
    if not sigmas or any(not (math.isfinite(v) and v >= 0.0) for v in sigmas):
        raise ValueError(f"sigmas: finite numbers >= 0 [m] expected, got {sigmas}")
    seeds = seed_count(seeds, 2 if quick else 50)
    common = {
        "risk.alpha": 0.05,
        "risk.theta": 0.001,
        **(QUICK_CROSSING if quick else {}),
        **(settings or {}),
    }
    path, specs = ws.scenario("crossing"), []
    for mode, setting in _METHODS:
        for sigma in sigmas:
            base = {
                **common,
                "risk.mode": mode,
                "prediction.setting": setting,
                "noise.observation_std": sigma,
                "noise.prediction_std": sigma,
            }
            if mode == "deterministic":
                # The deterministic constraint reads no samples, and its controller has one
                # sample slot per step; a larger error bank would not fit that slot.
                base["risk.n_samples"] = 1
            specs.extend(expand_grid(path, {}, seeds, base))
    frame = ws.sweep(specs, pool)
    by = {"risk.mode": "mode", "prediction.setting": "setting", "noise.observation_std": "sigma"}
    table = aggregate_runs(frame, by)
    methods = [
        f"{_METHOD_LABELS[m]} {s}" for m, s in zip(table["mode"], table["setting"], strict=True)
    ]
    table.insert(0, "method", methods)
    figures = {
        "collisions": save_figure(noise_collision_figure(table), ws.folder / "collisions"),
        "min_distance": save_figure(noise_distance_figure(table), ws.folder / "min_distance"),
    }
    tables = {"noise": ws.write_csv(table, "noise.csv")}
    parameters = {
        "scenario": "crossing",
        "sigmas": sigmas,
        "seeds": seeds,
        "methods": [list(m) for m in _METHODS],
        "overrides": common,
    }
    return ws.finish(parameters, figures, tables, sweep_results(frame))


def timing(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    *,
    scenarios_dir: str | Path | None = None,
    command: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Experiment 5: solve time per MPC step over the paper's Table II grid.

    Full: T in {5, 10, 20} x N_s in {10, 20, 30} on the quadrotor crossing (closed loop, both
    agents solving); quick: T = 5, N_s in {3, 5} on the double integrator. The cells run one
    after another in this process, so that they do not compete for cores. The table has one
    row per cell, with the paper's mean and std beside ours.

    Args:
        out_dir, quick, scenarios_dir, command, progress, settings: As in `prediction_errors`.
        pool: Unused (timings must not share the machine with other runs).

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "timing",
        "Solve time per MPC step (Table II)",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    horizons, samples = ([5], [3, 5]) if quick else ([5, 10, 20], [10, 20, 30])
    overrides = {"model.kind": "double_integrator"} if quick else {}
    scenario = load_scenario(ws.scenario("crossing"), overrides)
    grid = bench_grid(scenario, horizons, samples)
    atomic_write(ws.folder / "bench.json", lambda p: p.write_text(json.dumps(grid, indent=2)))
    table = timing_table(grid)
    fig = timing_figure(table, step_ms=1e3 * scenario.mpc.dt, title="Solve time per MPC step")
    figures = {"timing": save_figure(fig, ws.folder / "timing")}
    tables = {"timing": ws.write_csv(table, "timing.csv")}
    parameters = {
        "scenario": "crossing",
        "horizons": horizons,
        "samples": samples,
        "overrides": overrides,
    }
    results = {"cpu": grid["versions"]["cpu"], "solver_path": grid["cells"][0]["solver_path"]}
    return ws.finish(parameters, figures, tables, results)


# Name -> experiment function, in the paper's order.
EXPERIMENTS: dict[str, Callable[..., dict[str, Any]]] = {
    "prediction-errors": prediction_errors,
    "alpha-theta": alpha_theta,
    "formation6": formation6,
    "noise": noise,
    "timing": timing,
}
