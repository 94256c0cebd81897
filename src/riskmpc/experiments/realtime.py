"""The real-time experiment: formation6 over Zenoh on the real clock, repeated.

A process per robot and one for the world, paced at `sim.real_time_factor` (rtf): every
command must arrive within its period, and what a run does depends on the machine's load, so
one run says little. This repeats the run (one seed per repetition; the scenario has no noise,
so the seeds differ only by timing) at each rtf, one run at a time, and writes into
`out_dir/realtime/`: `results.parquet` (one row per run, resumable, with the deadline misses,
the world's lag and the message latency), `realtime.csv` (one row per rtf,
`riskmpc.experiments.tables.realtime_table`), the figure `realtime` and experiment.json.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from riskmpc.config import load_scenario
from riskmpc.experiments.paper import QUICK_CROSSING
from riskmpc.experiments.pools import LocalPool
from riskmpc.experiments.sweep import Pool, expand_grid
from riskmpc.experiments.tables import realtime_table
from riskmpc.experiments.workspace import Workspace, seed_count, sweep_results
from riskmpc.plotting import save_figure
from riskmpc.plotting.sweeps import realtime_figure

__all__ = ["REAL_TIME_FACTORS", "realtime"]

REAL_TIME_FACTORS = (1.0, 0.5)
# The quick version: the other experiments' quick crossing, twice as fast as real time.
_QUICK_FACTORS = (2.0,)


def realtime(
    out_dir: str | Path,
    quick: bool = False,
    pool: Pool | None = None,
    scenarios_dir: str | Path | None = None,
    command: str = "",
    progress: bool = True,
    seeds: int | None = None,
    factors: Sequence[float] | None = None,
    settings: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Repeat formation6 over Zenoh at each real-time factor; see the module docstring.

    Args:
        out_dir: Parent folder; writes `out_dir/realtime/`.
        quick: The crossing (double integrator) at rtf 2, for CI.
        pool: Ignored but for its type: the runs go one at a time on this machine, since
            each takes every core (a process per robot).
        seeds: Runs per rtf (default 10, --quick 2).
        factors: The real-time factors (default 1 and 0.5; each > 0: paced, not barrier).
        settings: Overrides for every run (`--set`).
    """
    if pool is not None and not isinstance(pool, LocalPool):
        raise ValueError("realtime: runs on this machine only (--pool local)")
    default = _QUICK_FACTORS if quick else REAL_TIME_FACTORS
    factors = list(default if factors is None else factors)
    if not factors or any(not 0 < f <= 10 for f in factors):
        raise ValueError(f"--rtfs: each real-time factor must be in (0, 10], got {factors}")
    ws = Workspace.create(
        "realtime",
        "Repeated runs over Zenoh on the real clock (formation6)",
        out_dir,
        quick,
        scenarios_dir,
        command,
        progress,
    )
    runs = seed_count(seeds, 2 if quick else 10)
    name = "crossing" if quick else "formation6"
    base = {**(QUICK_CROSSING if quick else {}), **(settings or {})}
    specs = expand_grid(
        ws.scenario(name), {"sim.real_time_factor": factors}, runs, base, runtime="zenoh"
    )
    probe = load_scenario(ws.scenario(name), base)
    frame = ws.sweep(specs, LocalPool(workers=1))
    table = realtime_table(frame, probe.world.floor_z + probe.world.floor_clearance)
    figure = realtime_figure(frame, probe.risk.d_min)
    figures = {"realtime": save_figure(figure, ws.folder / "realtime")}
    tables = {"realtime": ws.write_csv(table, "realtime.csv")}
    parameters = {"scenario": name, "factors": factors, "runs": runs, "overrides": base}
    return ws.finish(parameters, figures, tables, sweep_results(frame))
