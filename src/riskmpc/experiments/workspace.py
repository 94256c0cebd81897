"""An experiment's folder: where its scenarios come from, its single runs, its experiment.json."""

from __future__ import annotations

import json
import shlex
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from riskmpc import pipeline
from riskmpc.atomic import atomic_write
from riskmpc.config import ScenarioConfig
from riskmpc.experiments.pools import LocalPool
from riskmpc.experiments.sweep import Pool, RunSpec, run_sweep
from riskmpc.records.run_dir import versions

__all__ = ["Workspace", "find_scenarios_dir", "run_metrics", "seed_count", "sweep_results"]


@dataclass
class Workspace:
    """The folder `out_dir/<name>/` of one experiment, and what its experiment.json will say.

    Attributes:
        name: Experiment name ("alpha-theta").
        title: One line for people, e.g. "Minimum distance versus alpha and theta (Fig. 5)".
        folder: Where every file of the experiment goes.
        scenarios: Folder holding the scenario files.
        quick: Whether this is the quick version.
        command: The command line that reproduces the experiment.
        progress: Show progress bars (on stderr, only when it is a terminal).
        started: perf_counter() at creation [s], for the wall time.
    """

    name: str
    title: str
    folder: Path
    scenarios: Path
    quick: bool
    command: str
    progress: bool = True
    started: float = field(default_factory=time.perf_counter)

    @classmethod
    def create(
        cls,
        name: str,
        title: str,
        out_dir: str | Path,
        quick: bool,
        scenarios_dir: str | Path | None = None,
        command: str | None = None,
        progress: bool = True,
    ) -> Workspace:
        """Make `out_dir/<name>/`; `command` defaults to the equivalent `riskmpc experiment`."""
        folder = Path(out_dir) / name
        folder.mkdir(parents=True, exist_ok=True)
        if command is None:
            flags = ["--quick"] if quick else []
            command = shlex.join(["riskmpc", "experiment", name, *flags, "--out", str(out_dir)])
        scenarios = find_scenarios_dir(scenarios_dir)
        return cls(name, title, folder, scenarios, quick, command, progress)

    def scenario(self, stem: str) -> Path:
        """The scenario file `<scenarios>/<stem>.yaml`."""
        path = self.scenarios / f"{stem}.yaml"
        if not path.is_file():
            raise FileNotFoundError(f"scenarios_dir: {self.scenarios} has no {stem}.yaml")
        return path

    def write_csv(self, frame: pd.DataFrame, filename: str) -> Path:
        """Write a table into the folder, atomically; returns its path."""
        path = self.folder / filename
        atomic_write(path, lambda p: frame.to_csv(p, index=False))
        return path

    def single_run(self, scenario: ScenarioConfig) -> tuple[Path, dict[str, Any]]:
        """Run one scenario and save it as a run directory `<folder>/run/`.

        Returns:
            The run directory and its summary (as in summary.json, without the scenario).
        """
        console = Console(stderr=True)
        bar = Progress(
            TextColumn(f"[bold]{self.name}"),
            BarColumn(),
            TextColumn("t = {task.completed:.1f} / {task.total:.0f} s simulated"),
            TimeElapsedColumn(),
            console=console,
            disable=not self.progress or not console.is_terminal,
            transient=True,
        )
        with bar:
            task = bar.add_task(self.name, total=scenario.sim.t_final)
            result = pipeline.run(scenario, on_step=lambda k, t: bar.update(task, completed=t))
        run_dir = self.folder / "run"
        summary, _ = pipeline.record(run_dir, scenario, result, self.command, flight=False)
        return run_dir, summary

    def sweep(self, specs: list[RunSpec], pool: Pool | None) -> pd.DataFrame:
        """Run a sweep into `<folder>/results.parquet` (resuming it), seed-major; its rows."""
        # Seed-major order: a sweep stopped at any time has covered all points about equally, and
        # `seeds=K` then builds the tables from the K complete rounds without running them again.
        ordered = sorted(specs, key=lambda s: s.seed)
        results = self.folder / "results.parquet"
        return run_sweep(ordered, results, pool or LocalPool(), progress=self.progress)

    def finish(
        self,
        parameters: Mapping[str, Any],
        figures: Mapping[str, list[Path]],
        tables: Mapping[str, Path],
        results: Mapping[str, Any],
    ) -> dict[str, Any]:
        """Write experiment.json atomically.

        Args:
            parameters: What the experiment ran (grid, seeds, overrides).
            figures: Figure name -> its files (PNG first), inside the folder.
            tables: Table name -> its CSV file, inside the folder.
            results: A few headline numbers (JSON-ready).

        Returns:
            The content of experiment.json (paths relative to the folder) plus `out_dir`.
        """
        meta = {
            "name": self.name,
            "title": self.title,
            "quick": self.quick,
            "command": self.command,
            "parameters": dict(parameters),
            "wall_time_s": time.perf_counter() - self.started,
            "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
            "versions": versions(),
            "figures": {k: [self._relative(p) for p in v] for k, v in figures.items()},
            "tables": {k: self._relative(v) for k, v in tables.items()},
            "results": dict(results),
        }
        text = json.dumps(meta, indent=2, default=_json_default)
        atomic_write(self.folder / "experiment.json", lambda p: p.write_text(text))
        return {**meta, "out_dir": str(self.folder)}

    def _relative(self, path: Path) -> str:
        return Path(path).resolve().relative_to(self.folder.resolve()).as_posix()


def find_scenarios_dir(given: str | Path | None = None) -> Path:
    """The folder with crossing.yaml and formation6.yaml: `given`, ./scenarios, or the source's.

    Raises:
        FileNotFoundError: `given` is not a folder, or no default folder has crossing.yaml.
    """
    if given is not None:
        path = Path(given)
        if not path.is_dir():
            raise FileNotFoundError(f"scenarios_dir: {path} is not a folder")
        return path.resolve()
    # An editable install finds the repository's scenarios/ beside src/.
    for candidate in (Path.cwd() / "scenarios", Path(__file__).resolve().parents[3] / "scenarios"):
        if (candidate / "crossing.yaml").is_file():
            return candidate.resolve()
    raise FileNotFoundError(
        "scenarios_dir: no scenarios/crossing.yaml in the working directory or the source tree; "
        "pass the folder (CLI: --scenarios DIR)"
    )


def seed_count(seeds: int | None, default: int) -> int:
    """Seeds per point: `default` when None, else at least 1."""
    if seeds is None:
        return default
    if seeds < 1:
        raise ValueError(f"seeds: must be >= 1, got {seeds}")
    return seeds


def sweep_results(frame: pd.DataFrame) -> dict[str, Any]:
    """The headline numbers of a sweep for experiment.json: runs, failures, a few errors."""
    failed = frame["error"].notna()
    return {
        "runs": len(frame),
        "failed": int(failed.sum()),
        "errors": sorted(set(frame.loc[failed, "error"]))[:5],
        "results_file": "results.parquet",
    }


def run_metrics(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The headline numbers of one run's summary (exit status, distances [m], solve times [ms])."""
    keys = ("exit_status", "collision", "min_point_to_shape_m", "min_center_distance_m")
    out = {k: summary[k] for k in keys}
    out.update(fallbacks=summary["fallbacks"], duration_s=summary["duration_s"])
    out["solve_median_ms"] = summary["solve_time"]["median_ms"]
    out["solve_p95_ms"] = summary["solve_time"]["p95_ms"]
    out["run_wall_time_s"] = summary["wall_time_s"]
    return out


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
