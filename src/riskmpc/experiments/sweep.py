"""Parameter sweeps: a grid of overrides times seeds, one flat result row per run, and resuming.

A sweep is a list of `RunSpec`s. Each spec's id is a hash of what determines the run (the scenario
file's name, the overrides and the seed), so re-running the same sweep into the same results path
skips every run that already has a row and runs only the rest.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, cast

import numpy as np
import pandas as pd
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from riskmpc import pipeline
from riskmpc.atomic import atomic_write
from riskmpc.config import ScenarioError, load_scenario
from riskmpc.experiments.calibration import near_active_of_run
from riskmpc.experiments.store import finished_ids, write_consolidated, write_row
from riskmpc.pipeline import RUNTIMES
from riskmpc.records.metrics import summarize

__all__ = [
    "METRIC_COLUMNS",
    "RUNTIME_COLUMNS",
    "Pool",
    "RunSpec",
    "execute",
    "expand_grid",
    "run_sweep",
]

# Result columns every row has besides run_id, scenario, seed and the overrides.
METRIC_COLUMNS = (
    "exit_status",
    "collision",
    "min_center_distance_m",
    "min_point_to_shape_m",
    "min_altitude_m",
    "robot_contact_steps",
    "floor_contact_steps",
    "fallbacks",
    "duration_s",
    "solve_time_mean_ms",
    "solve_time_median_ms",
    "solve_time_p95_ms",
    "time_to_goal_s",
    "solve_time_p99_ms",
    "solve_time_max_ms",
    "budget_overrun_max_ms",
    "qp_time_max_ms",
    "over_budget_plus_qp",
    "certified_share",
    "braking_share",
    "min_altitude_plant_m",
    "max_tilt_rad",
    "path_ratio_mean",
    "deadlocked_agents",
    "agents",
    "goals_reached",
    "min_obstacle_distance_m",
    "wall_time_s",
    "error",
)
# Columns a zenoh run's row adds (`_runtime_metrics`).
RUNTIME_COLUMNS = (
    "deadline_misses",
    "deadline_misses_max",
    "late_commands",
    "world_max_lag_s",
    "latency_p50_ms",
    "latency_p99_ms",
)
_FLOAT_METRICS = frozenset(
    c for c in METRIC_COLUMNS if c.endswith(("_m", "_s", "_ms", "_rad", "_share", "_mean"))
)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    Attributes:
        run_id: Stable id: a hash of the scenario file's name, the overrides and the seed.
        scenario_path: The scenario YAML file, as given (relative paths resolve in the worker).
        overrides: Dotted-path overrides applied to the file ({"risk.alpha": 0.05}), no seed.
        seed: Seed of every random stream of the run (the scenario's `seed`).
    """

    run_id: str
    scenario_path: str
    overrides: dict[str, Any] = field(hash=False)
    seed: int
    # Where to keep the run's near-active constraint instances (`keep_instances`); None: not
    # kept. Not part of the id: the run is the same either way.
    instances_dir: str | None = field(default=None, compare=False)
    # "lockstep" (in this process) or "zenoh" (a process per robot and the world, on the real
    # clock `sim.real_time_factor`); part of the id unless lockstep, so older ids stay.
    runtime: str = "lockstep"

    @classmethod
    def create(
        cls,
        scenario_path: str | Path,
        overrides: Mapping[str, Any],
        seed: int,
        runtime: str = "lockstep",
    ) -> RunSpec:
        """A spec with its id computed from the scenario file's name, overrides, seed (and the
        runtime, unless lockstep)."""
        overrides = {k: _plain(v) for k, v in overrides.items()}
        if "seed" in overrides:
            raise ValueError("overrides: must not contain 'seed'; pass the seed separately")
        if runtime not in RUNTIMES:
            raise ValueError(f"runtime: must be one of {list(RUNTIMES)}, got {runtime!r}")
        key: dict[str, Any] = {
            "scenario": Path(scenario_path).stem,
            "overrides": overrides,
            "seed": int(seed),
        }
        if runtime != "lockstep":
            key["runtime"] = runtime
        text = json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)
        run_id = hashlib.sha256(text.encode()).hexdigest()[:16]
        return cls(run_id, str(scenario_path), overrides, int(seed), runtime=runtime)


def expand_grid(
    scenario_path: str | Path,
    grid: Mapping[str, Sequence[Any]],
    seeds: int | Sequence[int],
    base_overrides: Mapping[str, Any] | None = None,
    runtime: str = "lockstep",
) -> list[RunSpec]:
    """Every combination of the grid's values, each with every seed, validated before any run.

    Args:
        scenario_path: The scenario YAML file.
        grid: Dotted setting path -> the values to try, e.g. {"risk.alpha": [0.05, 0.1]}.
        seeds: A count n (seeds 0 .. n-1) or an explicit list of distinct seeds >= 0.
        base_overrides: Overrides applied to every run; their keys must not be in `grid`.
        runtime: Where every run runs, from `RUNTIMES`.

    Returns:
        The specs, grid points in the order of the cartesian product, seeds innermost.

    Raises:
        ValueError: a malformed grid or seed list; `ScenarioError` (a ValueError) naming the
            grid point and the offending setting if any combination is not a valid scenario.
    """
    base = dict(base_overrides or {})
    seed_list = _seed_list(seeds)
    _check_grid(grid, base)
    keys = list(grid)
    specs: list[RunSpec] = []
    for values in itertools.product(*(grid[k] for k in keys)):
        overrides = {**base, **dict(zip(keys, values, strict=True))}
        point = {**overrides, "seed": seed_list[0]}
        try:
            load_scenario(scenario_path, point)
        except ScenarioError as exc:
            raise ScenarioError(f"{scenario_path} with {point}", exc.messages) from None
        specs.extend(RunSpec.create(scenario_path, overrides, s, runtime) for s in seed_list)
    return specs


def execute(spec: RunSpec) -> dict[str, Any]:
    """Run one spec and return its flat result row; a run that raises is a row with `error` set.

    Returns:
        run_id, scenario (file stem), seed, one column per override (named by its dotted path),
        then `METRIC_COLUMNS`: exit_status, collision, closest approaches [m], the lowest
        altitude at the control instants [m], the physics plant's robot-robot and robot-floor
        contacts [1 ms steps] (None on plants without contacts), fallbacks,
        simulated duration [s], mean/median/p95 solve time over all agents' solves [ms],
        time_to_goal_s (the last agent's arrival, NaN unless every agent arrived), p99 and max
        solve time [ms], the largest overrun of the time budget [ms], the certified and braking
        shares of the agent-periods, the lowest altitude at any plant step [m], the largest roll
        or pitch [rad], the mean path-length ratio against the straight line, the deadlocked
        agents, the agents and how many reached their goals, the closest approach of a robot's
        centre to a static obstacle at any plant step [m] (NaN without obstacles),
        wall_time_s, and error (None, or "ExceptionType: message", also for a run that ended
        in an error with its records kept).
    """
    start = time.perf_counter()
    row: dict[str, Any] = {
        "run_id": spec.run_id,
        "scenario": Path(spec.scenario_path).stem,
        "seed": spec.seed,
        **spec.overrides,
    }
    if spec.runtime != "lockstep":
        row["runtime"] = spec.runtime
    try:
        scenario = load_scenario(spec.scenario_path, {**spec.overrides, "seed": spec.seed})
        result = pipeline.run(scenario, spec.runtime)
        summary = summarize(result.rollout)
        metrics, error = _flat_metrics(summary), summary.get("error")
        if spec.runtime == "zenoh":
            metrics.update(_runtime_metrics(result.runtime))
        if spec.instances_dir is not None:
            metrics.update(keep_instances(result, scenario, summary, spec))
    except Exception as exc:  # a failed run is a result of the sweep, kept rather than dropped
        metrics = {c: math.nan if c in _FLOAT_METRICS else None for c in METRIC_COLUMNS}
        if spec.runtime == "zenoh":
            metrics.update({c: math.nan for c in RUNTIME_COLUMNS})
        error = f"{type(exc).__name__}: {exc}"
    return {**row, **metrics, "wall_time_s": time.perf_counter() - start, "error": error}


def keep_instances(result, scenario, summary: dict[str, Any], spec: RunSpec) -> dict[str, Any]:
    """Write the run's near-active constraint instances to `<instances_dir>/<run_id>.parquet`
    (`riskmpc.experiments.calibration.near_active_of_run`: those within the band at planning
    time, with their out-of-sample losses), and return their count and violations for the row."""
    near = near_active_of_run(result, scenario, summary)
    near.insert(0, "run_id", spec.run_id)
    folder = Path(cast(str, spec.instances_dir))  # called for specs that name a folder
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write(folder / f"{spec.run_id}.parquet", lambda p: near.to_parquet(p, index=False))
    return {"near_active": len(near), "violations": int((near["F_plan"] > 0).sum())}


class Pool(Protocol):
    """Runs specs and yields their rows as they finish.

    Contract: every spec is run once with `execute`, and its row is yielded as soon as that run
    finishes, in completion order (not spec order). A run that raises still yields its row, with
    `error` set (`execute` does this). The rows are the same wherever they are computed, except
    for wall-clock timings. The returned iterator stops the remaining work when closed early.
    """

    def map_unordered(self, specs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]: ...


def run_sweep(
    specs: Iterable[RunSpec],
    results_path: str | Path,
    pool: Pool,
    progress: bool = True,
) -> pd.DataFrame:
    """Run every spec not yet in the results table, storing each row the moment it finishes.

    Args:
        specs: The sweep, e.g. from `expand_grid`; run ids must be unique.
        results_path: Parquet results file; its parts folder holds one file per finished run.
        pool: Where the runs execute (`LocalPool`, `RayPool`).
        progress: Show a progress bar with ETA on stderr (only when stderr is a terminal).

    Returns:
        The rows of `specs`, in their order. The results file holds these and any earlier rows.
    """
    specs = list(specs)
    if not specs:
        raise ValueError("specs: the sweep is empty")
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        repeated = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"specs: run ids must be unique, repeated: {repeated}")
    done = finished_ids(results_path)
    pending = [s for s in specs if s.run_id not in done]
    console = Console(stderr=True)
    bar = Progress(
        TextColumn("[bold]sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("errors: {task.fields[errors]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        disable=not progress or not console.is_terminal,
    )
    rows = pool.map_unordered(pending)
    try:
        with bar:
            # Runs found finished count as done; the ETA comes from this session's runs alone.
            task = bar.add_task(
                "sweep", total=len(specs), completed=len(specs) - len(pending), errors=0
            )
            errors = 0
            for row in rows:
                write_row(results_path, row)
                errors += row.get("error") is not None
                bar.update(task, advance=1, errors=errors)
    finally:
        # Closing the pool's generator stops its workers if we leave early (error, Ctrl-C).
        close = getattr(rows, "close", None)
        if close is not None:
            close()
    frame = write_consolidated(results_path)
    order = {run_id: n for n, run_id in enumerate(ids)}
    mine = frame[frame["run_id"].isin(order)]
    return mine.sort_values("run_id", key=lambda c: c.map(order)).reset_index(drop=True)


def _flat_metrics(summary: Mapping[str, Any]) -> dict[str, Any]:
    solve = summary["solve_time"]
    arrivals = [a["time_to_goal_s"] for a in summary["agents"].values()]
    contacts = summary.get("plant", {}).get("contacts", {})
    obstacles = summary.get("plant", {}).get("obstacles", {})
    reached = all(t is not None for t in arrivals)
    return {
        "exit_status": str(summary["exit_status"]),
        "collision": bool(summary["collision"]),
        "min_center_distance_m": float(summary["min_center_distance_m"]),
        "min_point_to_shape_m": float(summary["min_point_to_shape_m"]),
        "min_altitude_m": float(summary["min_altitude_m"]),
        "robot_contact_steps": contacts.get("robot_robot_steps"),
        "floor_contact_steps": contacts.get("robot_ground_steps"),
        "fallbacks": int(summary["fallbacks"]),
        "duration_s": float(summary["duration_s"]),
        "solve_time_mean_ms": float(solve["mean_ms"]),
        "solve_time_median_ms": float(solve["median_ms"]),
        "solve_time_p95_ms": float(solve["p95_ms"]),
        "time_to_goal_s": float(max(arrivals)) if reached and arrivals else math.nan,
        "solve_time_p99_ms": _float(solve.get("p99_ms")),
        "solve_time_max_ms": _float(solve.get("max_ms")),
        "budget_overrun_max_ms": _float(summary.get("budget_overrun_max_ms")),
        "qp_time_max_ms": _float(summary.get("qp_time_max_ms")),
        "over_budget_plus_qp": summary.get("over_budget_plus_qp"),
        "certified_share": _float(summary.get("certified_share")),
        "braking_share": _float(_braking_share(summary)),
        "min_altitude_plant_m": _float(summary.get("plant", {}).get("min_altitude_plant_m")),
        "max_tilt_rad": _float(summary.get("max_tilt_rad")),
        "path_ratio_mean": _float(_mean(a.get("path_ratio") for a in summary["agents"].values())),
        "deadlocked_agents": summary.get("deadlocked_agents"),
        "agents": len(arrivals),
        "goals_reached": sum(t is not None for t in arrivals),
        "min_obstacle_distance_m": _float(
            min(
                (o["min_point_to_shape_m"] for o in obstacles.values()),
                default=None,
            )
        ),
    }


def _runtime_metrics(runtime: Mapping[str, Any]) -> dict[str, Any]:
    """A zenoh run's clock and link: deadline misses (all agents, and the most of one agent),
    late commands, how far the world fell behind the clock [s], message latency [ms]."""
    agents = runtime["agents"].values()
    misses = [a["deadline_misses"] for a in agents]
    return {
        "deadline_misses": int(sum(misses)),
        "deadline_misses_max": int(max(misses, default=0)),
        "late_commands": int(sum(a["late_commands"] for a in agents)),
        "world_max_lag_s": float(runtime["world_max_lag_s"]),
        "latency_p50_ms": _float(runtime["latency"]["p50_ms"]),
        "latency_p99_ms": _float(runtime["latency"]["p99_ms"]),
    }


def _float(value: Any) -> float:
    return math.nan if value is None else float(value)


def _mean(values: Iterable[Any]) -> float | None:
    known = [float(v) for v in values if v is not None]
    return float(np.mean(known)) if known else None


def _braking_share(summary: Mapping[str, Any]) -> float | None:
    """The share of agent-periods on a braking branch (the braking QP or the braking law)."""
    agents = summary["agents"].values()
    periods = sum(a.get("steps", 0) for a in agents)
    braking = sum(a.get("fallbacks_by_kind", {}).get("fallback_brake", 0) for a in agents)
    return braking / periods if periods else None


def _plain(value: Any) -> Any:
    # NumPy scalars would break the JSON run id and the YAML round trip of the overrides.
    return value.item() if isinstance(value, np.generic) else value


def _seed_list(seeds: int | Sequence[int]) -> list[int]:
    if isinstance(seeds, bool):
        raise ValueError(f"seeds: expected a count >= 1 or a list of seeds, got {seeds!r}")
    if isinstance(seeds, int | np.integer):
        if seeds < 1:
            raise ValueError(f"seeds: a count must be >= 1, got {seeds}")
        return list(range(int(seeds)))
    out = [_plain(s) for s in seeds]
    if not out or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in out):
        raise ValueError(f"seeds: expected a non-empty list of integers >= 0, got {list(seeds)}")
    if len(set(out)) != len(out):
        raise ValueError(f"seeds: must be distinct, got {out}")
    return out


def _check_grid(grid: Mapping[str, Sequence[Any]], base: Mapping[str, Any]) -> None:
    if "seed" in grid or "seed" in base:
        raise ValueError("grid, base_overrides: 'seed' is set by the seeds argument, not here")
    for key, values in grid.items():
        if not isinstance(key, str) or not key:
            raise ValueError(f"grid: keys must be dotted setting paths, got {key!r}")
        if key in base:
            raise ValueError(f"grid: '{key}' is also in base_overrides; set it in one place")
        if isinstance(values, str | bytes) or not isinstance(values, Sequence) or not values:
            raise ValueError(f"grid: '{key}' needs a non-empty list of values, got {values!r}")
        canonical = [json.dumps(_plain(v), sort_keys=True) for v in values]
        if len(set(canonical)) != len(canonical):
            raise ValueError(f"grid: '{key}' lists a value twice: {list(values)}")
