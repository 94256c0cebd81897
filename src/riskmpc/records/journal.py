"""The run journal: a run's periods written to disk as it goes, so that a crash loses little.

`riskmpc run` keeps everything in memory and writes its records at the end. Beside that, the
journal (`RUN_DIR/journal/`) gets the rows of steps.parquet as the periods happen: one Parquet
segment every `flush_s` seconds of wall time, each written atomically (`riskmpc.atomic`), so
that a segment on disk is whole whatever killed the run (SIGKILL, the OOM killer, a power cut).
A run that ends normally, by an error or by a signal writes its full records and deletes its
journal; one that was killed leaves the journal, which `riskmpc recover RUN_DIR` (`recover`)
turns into steps.parquet and a summary.json of the run up to the last segment.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from riskmpc.agent import AgentStep
from riskmpc.atomic import atomic_write
from riskmpc.config import ScenarioConfig
from riskmpc.dynamics import Dynamics
from riskmpc.types import ExitStatus, FloatArray, SolveStatus

__all__ = ["JOURNAL_DIR", "Journal", "recover", "step_row", "table_summary"]

JOURNAL_DIR = "journal"
_RUN_FILE = "run.json"
_SEGMENT = "steps-{:06d}-{:06d}.parquet"


def step_row(
    agent_id: str,
    k: int,
    time_s: float,
    state: FloatArray,
    step: AgentStep | None,
    dynamics: Dynamics,
    final: bool = False,
) -> dict[str, Any]:
    """One row of steps.parquet: agent `agent_id` at control instant k, with the step it took
    there (None: none came, "missing", or the run's last state, "final")."""
    x = np.asarray(state, float)
    row = {
        "agent": agent_id,
        "step": k,
        "time_s": time_s,
        "px": x[0],
        "py": x[1],
        "pz": x[2],
        "yaw": dynamics.yaw(x),
        "status": step.result.status.value if step else ("final" if final else "missing"),
        "certified": step.result.certified if step else False,
        "solver_status": step.result.solver_status if step else "",
        "solve_time_s": step.result.solve_time_s if step else np.nan,
        "qp_time_max_s": step.result.qp_time_max_s if step else np.nan,
        "iterations": step.result.iterations if step else -1,
        "qps": step.result.qps if step else -1,
        "max_violation": step.result.max_violation if step else np.nan,
        "constrained_neighbours": step.constrained_neighbours if step else -1,
    }
    row.update(zip(dynamics.state_names, x, strict=True))
    command = step.result.command if step else np.full(dynamics.n_u, np.nan)
    row.update(zip(dynamics.input_names, command, strict=True))
    return row


class Journal:
    """The periods of one run, written to `out_dir/journal/` every `flush_s` of wall time.

    Args:
        out_dir: The run directory.
        scenario: The validated scenario (kept with the segments for `recover`).
        command: The command line that started the run.
        dynamics: The robots' model (state and input names of the rows).
        versions: `riskmpc.records.run_dir.versions()` of the run.
        flush_s: Wall time between segments [s]; what a kill can lose at most.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike[str],
        scenario: ScenarioConfig,
        command: str,
        dynamics: Dynamics,
        versions: Mapping[str, str],
        flush_s: float = 2.0,
    ) -> None:
        self.folder = Path(out_dir) / JOURNAL_DIR
        self.dynamics, self.flush_s = dynamics, flush_s
        if self.folder.exists():
            shutil.rmtree(self.folder)  # an earlier run's, never to be mixed with this one's
        # Written with the first segment: a run refused before its first period leaves nothing.
        self._head = {
            "scenario": scenario.model_dump(mode="json"),
            "command": command,
            "versions": dict(versions),
            "started_at": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        self.segments = 0  # written so far
        self._rows: list[dict[str, Any]] = []
        self._first: int | None = None
        self._last = -1
        self._flushed_at = time.monotonic()

    def period(
        self,
        k: int,
        time_s: float,
        states: Mapping[str, FloatArray],
        steps: Mapping[str, AgentStep | None],
    ) -> None:
        """Period k: every agent's state at t_k and the step it took there (None: none came)."""
        for agent_id, x in states.items():
            self._rows.append(step_row(agent_id, k, time_s, x, steps.get(agent_id), self.dynamics))
        self._first = k if self._first is None else self._first
        self._last = k
        if time.monotonic() - self._flushed_at >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        """Write the periods since the last segment as one segment (atomically)."""
        self._flushed_at = time.monotonic()
        if not self._rows or self._first is None:
            return
        if not self.segments:
            text = json.dumps(self._head, indent=2)
            atomic_write(self.folder / _RUN_FILE, lambda p: p.write_text(text))
        table = pd.DataFrame(self._rows)
        path = self.folder / _SEGMENT.format(self._first, self._last)
        atomic_write(path, lambda p: table.to_parquet(p, index=False))
        self._rows, self._first = [], None
        self.segments += 1

    def discard(self) -> None:
        """The run's full records are written: the journal is no longer needed."""
        shutil.rmtree(self.folder, ignore_errors=True)


def recover(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Write steps.parquet and summary.json of a killed run from its journal; the summary.

    The summary has what the rows give (`table_summary`); what only the plant knew (distances
    at every plant step, contacts, the closest approach to a shape) is None, and
    `recovered` says so. The journal is deleted once both files are written.

    Raises:
        FileNotFoundError: `run_dir` has no journal: a run saved whole has none, and one
            killed before its first segment (a couple of seconds in) has none yet.
    """
    folder = Path(run_dir) / JOURNAL_DIR
    head_file = folder / _RUN_FILE
    if not head_file.is_file():
        saved = Path(run_dir) / "summary.json"
        status = json.loads(saved.read_text()).get("exit_status") if saved.is_file() else None
        why = {
            None: "",
            ExitStatus.KILLED.value: ": it was recovered already",
        }.get(status, ": the run was saved whole, nothing to recover")
        raise FileNotFoundError(f"{run_dir} has no journal ({JOURNAL_DIR}/{_RUN_FILE}){why}")
    head = json.loads(head_file.read_text())
    segments = sorted(folder.glob("steps-*.parquet"))
    scenario = ScenarioConfig.model_validate(head["scenario"])
    table = pd.concat([pd.read_parquet(p) for p in segments], ignore_index=True)
    # steps.parquet's order: agent by agent as the scenario lists them, period by period.
    order = table["agent"].map({a.id: n for n, a in enumerate(scenario.agents)})
    table = table.iloc[np.lexsort((table["step"].to_numpy(), order.to_numpy()))]
    table = table.reset_index(drop=True)
    summary = {
        **table_summary(table, scenario),
        "command": head["command"],
        "recovered": {
            "from": f"{JOURNAL_DIR}/ ({len(segments)} segments)",
            "started_at": head["started_at"],
            "missing": "the plant's own metrics (closest approach between shapes, every "
            "plant step's altitude, contacts, collision), the audit record and flight.mcap",
        },
        "scenario": head["scenario"],
        "versions": head["versions"],
    }
    out = Path(run_dir)
    atomic_write(out / "steps.parquet", lambda p: table.to_parquet(p, index=False))
    atomic_write(out / "summary.json", lambda p: p.write_text(json.dumps(summary, indent=2)))
    shutil.rmtree(folder)
    return summary


def table_summary(table: pd.DataFrame, scenario: ScenarioConfig) -> dict[str, Any]:
    """The metrics of a run that its steps table alone gives, at the control instants.

    Distances are between the robots' centres (the shapes' distance needs the plant's check at
    every plant step); a goal is reached at the first instant within the goal tolerance.
    """
    goals = {a.id: np.asarray(a.goal, float) for a in scenario.agents}
    stepped = table[table["status"].isin([s.value for s in SolveStatus])]
    agents = {}
    for agent_id, rows in table.groupby("agent", sort=False):
        rows = rows.sort_values("step")
        xyz = rows[["px", "py", "pz"]].to_numpy()
        near = np.linalg.norm(xyz - goals[str(agent_id)], axis=1) <= scenario.sim.goal_tolerance
        own = stepped[stepped["agent"] == agent_id]
        agents[str(agent_id)] = {
            "time_to_goal_s": float(rows["time_s"].to_numpy()[near][0]) if near.any() else None,
            "min_altitude_m": float(xyz[:, 2].min()),
            "path_length_m": float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum()),
            "steps": len(own),
            "solver_statuses": own["solver_status"].value_counts().to_dict(),
            "certified": int(own["certified"].sum()),
            "solve_time": _solve_time(own["solve_time_s"].to_numpy()),
        }
    by_step = table.pivot_table(index="step", columns="agent", values=["px", "py", "pz"])
    positions = np.stack(
        [by_step[c].to_numpy() for c in ("px", "py", "pz")], axis=-1
    )  # (steps, agents, 3)
    gaps = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    gaps[:, np.eye(positions.shape[1], dtype=bool)] = np.inf
    times = [a["time_to_goal_s"] for a in agents.values()]
    return {
        "exit_status": ExitStatus.KILLED.value,
        "error": "the run's process was killed; recovered from its journal up to "
        f"t = {table['time_s'].max():.2f} s",
        "collision": None,
        "duration_s": float(table["time_s"].max()),
        "time_to_all_goals_s": None if None in times else max(times),
        "min_center_distance_m": float(np.nanmin(gaps)) if positions.shape[1] > 1 else None,
        "min_point_to_shape_m": None,
        "min_altitude_m": float(table["pz"].min()),
        "certified_share": float(stepped["certified"].mean()) if len(stepped) else None,
        "solve_time": _solve_time(stepped["solve_time_s"].to_numpy()),
        "agents": agents,
    }


def _solve_time(seconds: FloatArray) -> dict[str, float | None]:
    ms = 1e3 * seconds[np.isfinite(seconds)]
    if not ms.size:
        return {"median_ms": None, "p99_ms": None, "max_ms": None}
    return {
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
    }
