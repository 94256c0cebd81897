"""The baselines experiment: DR-CVaR against the planners a user would pick instead.

On the same scenarios and the same noise, every method flies with the shipped defaults:
DR-CVaR (the paper's), the deterministic constraint (the paper's baseline), chance-constrained
MPC with Gaussian errors (`risk.mode: chance`, Zhu & Alonso-Mora) and ORCA (`risk.mode: orca`,
RVO2 through pyrvo, flown by the model's velocity loop). It writes into `out_dir/baselines/`
the generated scenarios, `results.parquet` (one row per run, resumable), `instances/` (each
run's near-active constraint instances, `riskmpc.experiments.sweep.keep_instances`), `baselines.csv`
(`riskmpc.experiments.tables.baselines_table`), `baselines_by_step.csv` (each method's
violation rate per horizon step l), the figures `frontier` and `violations_by_step`, and
experiment.json.

Runs keep the real-time budget (`mpc.time_budget_s`), as the other swarm runs do; the quick
version lifts it so that CI does not depend on the load.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import pandas as pd

from riskmpc.atomic import atomic_write
from riskmpc.experiments.calibration import calibration_table
from riskmpc.experiments.paper import QUICK_CROSSING
from riskmpc.experiments.sweep import Pool, RunSpec, expand_grid
from riskmpc.experiments.tables import baselines_table
from riskmpc.experiments.workspace import Workspace, seed_count, sweep_results
from riskmpc.generators import circle_scenario, forest_scenario, scenario_yaml
from riskmpc.plotting import save_figure
from riskmpc.plotting.sweeps import frontier_figure, violations_by_step_figure

__all__ = ["METHODS", "baselines"]

METHODS = ("drcvar", "deterministic", "chance", "orca")
_SIGMAS = (0.0, 0.1, 0.3)
_CIRCLES = (8, 16, 32)
_FOREST_AGENTS = 16
_PILLARS = (40,)
_QUICK_SIGMAS = (0.0, 0.3)
_QUICK_CIRCLE = 4
_QUICK: dict[str, Any] = {
    "model.kind": "double_integrator",
    "mpc.horizon": 10,
    "risk.n_samples": 5,
    "sim.t_final": 12.0,
    "mpc.time_budget_s": 10.0,
}


def _scenarios(
    ws: Workspace, quick: bool, seeds: int, sizes: Sequence[int], pillars: Sequence[int]
) -> list[tuple[Path, str, list[int]]]:
    """(scenario file, case name, seeds) of every scenario: the shipped ones run every seed on
    one file, the generated ones get a file per seed (seed > 0 jitters their starts)."""
    cases: list[tuple[Path, str, list[int]]] = [(ws.scenario("crossing"), "crossing", [])]
    folder = ws.folder / "scenarios"
    folder.mkdir(exist_ok=True)
    generated: list[tuple[str, Any]] = []
    if not quick:
        cases.append((ws.scenario("formation6"), "formation6", []))
    radius = 4.0 if quick else None
    for n in sizes:
        generated.append((f"circle{n}", lambda s, n=n: circle_scenario(n, radius=radius, seed=s)))
    for m in pillars:
        generated.append(
            (
                f"forest{_FOREST_AGENTS}-{m}",
                lambda s, m=m: forest_scenario(_FOREST_AGENTS, m, seed=s),
            )
        )
    cases = [(path, name, list(range(seeds))) for path, name, _ in cases]
    for name, make in generated:
        for seed in range(seeds):
            path = folder / f"{name}-s{seed}.yaml"
            text = scenario_yaml(make(seed))
            atomic_write(path, partial(Path.write_text, data=text))
            cases.append((path, name, [seed]))
    return cases


def baselines(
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
    sizes: Sequence[int] | None = None,
    pillars: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Every method of `METHODS` on every scenario, at every noise level, distributed setting.

    Full: the crossing, formation6, the antipodal circle with 8, 16 and 32 robots and a forest
    of 16 robots through 40 pillars; sigma in {0, 0.1, 0.3} m (perception and prediction
    noise); 20 seeds. Quick: the crossing (`QUICK_CROSSING`) and a 4-robot circle on the double
    integrator, sigma in {0, 0.3}, one seed.

    Args:
        out_dir, scenarios_dir, command, progress: As in `riskmpc.experiments.paper`.
        quick: The quick version above.
        pool: Runs the sweep; default a local process pool with one worker per core.
        settings: Settings for every run (section.field -> value), over the experiment's own.
        seeds: Seeds per case (0 .. seeds-1); default 20, or 1 when quick.
        sigmas: The noise stds [m]; default as above.
        sizes: The circles' robot counts; default as above ([] for none).
        pillars: Pillar counts of the 16-robot forests; default as above ([] for none).

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "baselines",
        "DR-CVaR against chance-constrained MPC, ORCA and the deterministic constraint",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    seeds = seed_count(seeds, 1 if quick else 20)
    sigmas = [
        float(v) for v in (sigmas if sigmas is not None else (_QUICK_SIGMAS if quick else _SIGMAS))
    ]
    if not sigmas or any(not (math.isfinite(v) and v >= 0.0) for v in sigmas):
        raise ValueError(f"sigmas: finite numbers >= 0 [m] expected, got {sigmas}")
    sizes = list(sizes if sizes is not None else ((_QUICK_CIRCLE,) if quick else _CIRCLES))
    pillars = list(pillars if pillars is not None else (() if quick else _PILLARS))
    specs: list[RunSpec] = []
    cases: dict[str, str] = {}
    for path, case, case_seeds in _scenarios(ws, quick, seeds, sizes, pillars):
        cases[path.stem] = case
        common = {
            "prediction.setting": "distributed",
            **(_QUICK if quick else {}),
            **(QUICK_CROSSING if quick and case == "crossing" else {}),
            **(settings or {}),
        }
        for mode in METHODS:
            for sigma in sigmas:
                base = {
                    **common,
                    "risk.mode": mode,
                    "noise.observation_std": sigma,
                    "noise.prediction_std": sigma,
                }
                if mode == "deterministic":
                    # One sample slot per step: the deterministic constraint reads none.
                    base["risk.n_samples"] = 1
                # Each run keeps its near-active constraint instances: the calibration of
                # every method, measured as `riskmpc experiment calibration` does.
                specs.extend(
                    dataclasses.replace(spec, instances_dir=str(ws.folder / "instances"))
                    for spec in expand_grid(path, {}, case_seeds, base)
                )
    frame = ws.sweep(specs, pool)
    frame["case"] = [cases.get(stem, stem) for stem in frame["scenario"]]
    table = baselines_table(frame)
    steps = _violations_by_step(ws.folder / "instances", frame)
    figures = {"frontier": save_figure(frontier_figure(table), ws.folder / "frontier")}
    tables = {"baselines": ws.write_csv(table, "baselines.csv")}
    if len(steps):
        figure = violations_by_step_figure(steps)
        figures["violations_by_step"] = save_figure(figure, ws.folder / "violations_by_step")
        tables["by_step"] = ws.write_csv(steps, "baselines_by_step.csv")
    parameters = {
        "methods": list(METHODS),
        "cases": sorted(set(cases.values())),
        "circle_sizes": sizes,
        "forest_pillars": pillars,
        "sigmas": sigmas,
        "seeds": seeds,
        "setting": "distributed",
        "overrides": {**(_QUICK if quick else {}), **(settings or {})},
    }
    return ws.finish(parameters, figures, tables, sweep_results(frame))


def _violations_by_step(folder: Path, frame: pd.DataFrame) -> pd.DataFrame:
    """`calibration_table` per (method, sigma) and step l, over the near-active instances every
    run of the cell kept (pooled over the cases); no rows where none were kept."""
    parts = []
    for (method, sigma), runs in frame.groupby(["risk.mode", "noise.observation_std"]):
        files = [folder / f"{run}.parquet" for run in runs["run_id"]]
        kept = [pd.read_parquet(f) for f in files if f.exists()]
        instances = pd.concat(kept, ignore_index=True) if kept else pd.DataFrame()
        if len(instances):
            parts.append(calibration_table(instances).assign(method=method, sigma=sigma))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
