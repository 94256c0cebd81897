"""The swarm scaling experiment: the antipodal circle for N robots and pillar forests of 16.

Not one of the paper's experiments: it asks how the method holds up as the swarm grows, on the
benchmarks the swarm planners use (RVO2, MADER, GCBF+). It writes into `out_dir/scaling/`
the generated scenarios (`scenarios/*.yaml`), `results.parquet` (one row per run, resumable),
`scaling.csv` (one row per case, `riskmpc.experiments.tables.scaling_table`), the figures
`solve_time` and `time_to_goals`, and experiment.json.

Runs keep the shipped defaults, with the real-time budget (`mpc.time_budget_s`), so their
numbers depend on the machine's load; the table reports the budget's cuts and overruns.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from riskmpc.atomic import atomic_write
from riskmpc.experiments.sweep import Pool, RunSpec, expand_grid
from riskmpc.experiments.tables import scaling_table
from riskmpc.experiments.workspace import Workspace, seed_count, sweep_results
from riskmpc.generators import circle_scenario, forest_scenario, scenario_yaml
from riskmpc.plotting import save_figure
from riskmpc.plotting.sweeps import scaling_goals_figure, scaling_solve_figure

__all__ = ["CIRCLE_SIZES", "FOREST_PILLARS", "scaling"]

CIRCLE_SIZES = (2, 4, 8, 16, 32, 64)
FOREST_AGENTS = 16
FOREST_PILLARS = (20, 40, 60)
SETTINGS = ("distributed", "decentralized")
# The quick version: the double integrator on a small circle and a small forest, with no
# wall-clock cut, so that CI checks the pipeline in seconds and does not depend on the load.
_QUICK_SIZES = (2, 4)
_QUICK_OVERRIDES: dict[str, Any] = {
    "model.kind": "double_integrator",
    "mpc.horizon": 10,
    "risk.n_samples": 5,
    "sim.t_final": 12.0,
    "mpc.time_budget_s": 10.0,
}


def _cases(
    quick: bool, sizes: Sequence[int], pillars: Sequence[int], seeds: int
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """(scenario data, case columns) of every generated scenario, one per seed."""
    cases = []
    for seed in range(seeds):
        for n in sizes:
            data = circle_scenario(n, radius=4.0 if quick else None, seed=seed)
            cases.append((data, {"kind": "circle", "agents": n, "pillars": 0}))
        for m in pillars:
            agents = 4 if quick else FOREST_AGENTS
            data = forest_scenario(agents, m, seed=seed, field_m=6.0 if quick else None)
            cases.append((data, {"kind": "forest", "agents": agents, "pillars": m}))
    return cases


def scaling(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    *,
    scenarios_dir: str | Path | None = None,
    command: str | None = None,
    progress: bool = True,
    settings: Mapping[str, Any] | None = None,
    seeds: int | None = None,
    sizes: Sequence[int] | None = None,
    pillars: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Circle with N robots and forests of 16 robots, each in both prediction settings.

    Full: N in {2, 4, 8, 16, 32, 64} on the circle (radius max(8 m, 2.5 m x N / 2 pi)) and 16
    robots through 20, 40 and 60 pillars, quadrotors with the shipped defaults, 5 seeds; seed
    0 is the symmetric circle, the others jitter starts and goals by up to 0.1 m. Quick: N in
    {2, 4} on a 4 m circle and 4 robots through 4 pillars of a 6 m field, double integrator at
    T = 10, one seed.

    Args:
        out_dir, scenarios_dir, command, progress: As in `riskmpc.experiments.paper`.
        quick: The quick version above.
        pool: Runs the sweep; default a local process pool with one worker per core.
        settings: Settings for every run (section.field -> value), over the experiment's own.
        seeds: Seeds per case (0 .. seeds-1); default 5, or 1 when quick.
        sizes: Circle sizes N to run (each 2..64); default as above.
        pillars: Pillar counts of the forests (each 0..60); default as above; [] for none.

    Returns:
        The content of experiment.json plus `out_dir`.
    """
    ws = Workspace.create(
        "scaling",
        "Swarm scaling: the antipodal circle and pillar forests",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    seeds = seed_count(seeds, 1 if quick else 5)
    sizes = list(sizes if sizes is not None else (_QUICK_SIZES if quick else CIRCLE_SIZES))
    pillars = list(pillars if pillars is not None else ((4,) if quick else FOREST_PILLARS))
    if not sizes and not pillars:
        raise ValueError("sizes, pillars: nothing to run (both are empty)")
    base = {**(_QUICK_OVERRIDES if quick else {}), **(settings or {})}
    scenario_dir = ws.folder / "scenarios"
    scenario_dir.mkdir(exist_ok=True)
    specs: list[RunSpec] = []
    columns: dict[str, dict[str, Any]] = {}
    for data, case in _cases(quick, sizes, pillars, seeds):
        stem = f"{data['name']}-p{case['pillars']}-s{data['seed']}"
        path = scenario_dir / f"{stem}.yaml"
        text = scenario_yaml(data)
        atomic_write(path, partial(Path.write_text, data=text))
        columns[stem] = case
        grid = {"prediction.setting": list(SETTINGS)}
        specs.extend(expand_grid(path, grid, [data["seed"]], base))
    frame = ws.sweep(specs, pool)
    for name in ("kind", "agents", "pillars"):
        # The run's own agent count is in the row already; the case's fills runs that failed.
        frame[name] = [columns[stem][name] for stem in frame["scenario"]]
    table = scaling_table(frame)
    figures = {}
    if sizes:
        figures["solve_time"] = save_figure(scaling_solve_figure(table), ws.folder / "solve_time")
        figures["time_to_goals"] = save_figure(
            scaling_goals_figure(table), ws.folder / "time_to_goals"
        )
    tables = {"scaling": ws.write_csv(table, "scaling.csv")}
    parameters = {
        "circle_sizes": sizes,
        "forest_agents": 4 if quick else FOREST_AGENTS,
        "forest_pillars": pillars,
        "settings": list(SETTINGS),
        "seeds": seeds,
        "overrides": base,
    }
    return ws.finish(parameters, figures, tables, sweep_results(frame))
