"""Run directories on disk: summary.json, the per-step table and the audit record.

The audit record (one NPZ per agent, `audit_<id>.npz`, no pickle) is public interface; its
arrays are documented in docs/method.md ("Audit record"). The human-readable neighbour arrays
(predictions, shapes, samples) come from the same `NeighbourForecast.at` calls that fill the NLP
parameters, for the pruned neighbours too; `params` is the exact vector each solve was given.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from functools import partial
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from riskmpc.atomic import atomic_write
from riskmpc.config import ScenarioConfig
from riskmpc.constraints.base import effective_arrays
from riskmpc.control.protocol import Controller
from riskmpc.dynamics import codegen
from riskmpc.records.journal import step_row
from riskmpc.runtime.result import Rollout
from riskmpc.types import FloatArray

__all__ = [
    "AUDIT_VERSION",
    "audit_arrays",
    "load_audit",
    "load_summary",
    "save_run",
    "source_revision",
    "versions",
]

AUDIT_VERSION = 4


_PACKAGES = (
    "riskmpc",
    "casadi",
    "daqp",
    "numpy",
    "scipy",
    "pydantic",
    "clarabel",
    "matplotlib",
    "pandas",
    "pyarrow",
    "eclipse-zenoh",
    "cryptography",
)


def versions() -> dict[str, str]:
    """Versions of Python and the libraries a result depends on, plus the machine."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["cpu"] = _cpu_name()
    out["riskmpc_source"] = source_revision()
    # Compiled or interpreted model functions (same results; the timings differ).
    out["model_code"] = codegen.model_code()
    return out


def source_revision() -> str:
    """The git commit of the riskmpc source tree, "+dirty" when tracked files differ from it.

    "unknown" when the package is not run from a git checkout (an installed wheel) or git is
    missing; the package version then identifies the code.
    """
    here = Path(__file__).resolve().parents[1]  # the riskmpc package, not only records/

    def git(*args: str) -> str:
        done = subprocess.run(
            ["git", "-C", str(here), *args], capture_output=True, text=True, timeout=10, check=True
        )
        return done.stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", str(here))
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{commit}+dirty" if dirty else commit


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _padded(rows: list[FloatArray]) -> FloatArray:
    """Stack vectors of different lengths (pruned NLPs differ in size), NaN after each end."""
    out = np.full((len(rows), max((len(r) for r in rows), default=0)), np.nan)
    for k, row in enumerate(rows):
        out[k, : len(row)] = row
    return out


def audit_arrays(agent_id: str, rollout: Rollout, controller: Controller) -> dict[str, Any]:
    """The audit arrays of one agent (see docs/method.md, "Audit record").

    The neighbour arrays have one slot per neighbour the controller worked on at that step
    (all of them unless it chose, nearest first on the halfspace path): `slot_neighbour` says
    which neighbour each slot holds (an index into `neighbour_ids`, -1 for an empty slot),
    and the slots' data is NaN where empty.
    """
    steps = rollout.steps[agent_id]
    params = [s.result.record.params for s in steps]
    T, pos = controller.config.horizon, controller.dynamics.position_index
    neighbours = _neighbour_ids(steps)
    index = {j: n for n, j in enumerate(neighbours)}
    slots = max((len(s.forecasts) for s in steps), default=0)
    n_s = next((f.samples.shape[1] for s in steps for f in s.forecasts.values()), 1)
    m = next((f.A.shape[0] for s in steps for f in s.forecasts.values()), 6)
    K = len(steps)
    alpha = np.array([s.alpha for s in steps])
    d_min = np.array([s.d_min for s in steps])
    slot_neighbour = np.full((K, slots), -1, dtype=np.int64)
    arrays = {
        "predicted_positions": np.full((K, slots, T, 3), np.nan),
        "A": np.full((K, slots, m, 3), np.nan),
        "b": np.full((K, slots, m), np.nan),
        "samples": np.full((K, slots, T, n_s, 3), np.nan),
        "weights": np.full((K, slots, T, n_s), np.nan),
        "theta": np.full((K, slots, T), np.nan),
        "errors": np.full((K, slots, T, 3), np.nan),
    }
    active = np.zeros((K, len(neighbours)), dtype=bool)
    for k, s in enumerate(steps):
        for slot, (j, f) in enumerate(s.forecasts.items()):
            slot_neighbour[k, slot] = index[j]
            samples, weights, theta = effective_arrays(f.samples, f.weights, s.theta)
            arrays["predicted_positions"][k, slot] = f.centers
            arrays["A"][k, slot], arrays["b"][k, slot] = f.A, f.b
            arrays["samples"][k, slot], arrays["weights"][k, slot] = samples, weights
            arrays["theta"][k, slot] = theta
            arrays["errors"][k, slot] = s.errors[j]
        active[k, [index[j] for j in s.active]] = True
    return {
        "audit_version": np.array(AUDIT_VERSION),
        "agent_id": np.array(agent_id),
        "neighbour_ids": np.array(neighbours, dtype=str),
        "slot_neighbour": slot_neighbour,
        "constraint": np.array(controller.constraint.name),
        "lambda_sharing": np.array(
            getattr(getattr(controller.constraint, "lambda_sharing", None), "value", "")
        ),
        "time": np.array([rollout.times[s.plan.step] for s in steps]),
        "solver_path": np.array(controller.solver_path),
        "state": np.array([s.result.states[0] for s in steps]),
        "goal_state": np.array([s.goal_state for s in steps]),
        "alpha": alpha,
        "d_min": d_min,
        "planned_states": np.array([s.result.states for s in steps]),
        "planned_positions": np.array([s.result.states[:, pos] for s in steps]),
        "command": np.array([s.result.command for s in steps]),
        "active": active,
        **arrays,
        "status": np.array([s.result.status.value for s in steps], dtype=str),
        "certified": np.array([s.result.certified for s in steps], dtype=bool),
        "solver_status": np.array([s.result.solver_status for s in steps], dtype=str),
        "solve_time_s": np.array([s.result.solve_time_s for s in steps]),
        "iterations": np.array([s.result.iterations for s in steps]),
        "qps": np.array([s.result.qps for s in steps]),
        "max_violation": np.array([s.result.max_violation for s in steps]),
        "params": _padded(params),
        "initial_guess": _padded([s.result.record.initial_guess for s in steps]),
        "solution": _padded([s.result.record.solution for s in steps]),
    }


def _neighbour_ids(steps: list[Any]) -> list[str]:
    """Every neighbour any step worked on, in the order they first appear."""
    seen: dict[str, None] = {}
    for s in steps:
        seen.update(dict.fromkeys(s.forecasts))
        seen.update(dict.fromkeys(s.active))
    return list(seen)


def _step_table(rollout: Rollout, controllers: dict[str, Controller]) -> pd.DataFrame:
    """One row per agent and control instant; the last row of an agent is the final state."""
    rows = []
    for agent_id, steps in rollout.steps.items():
        dyn = controllers[agent_id].dynamics
        # A step belongs to the period of its observation; the multi-process runtime can leave
        # periods without one (a late, dead or restarting controller): "missing".
        by_period = {s.plan.step: s for s in steps}
        last = len(rollout.states[agent_id]) - 1
        for k, x in enumerate(rollout.states[agent_id]):
            step = by_period.get(k)
            rows.append(step_row(agent_id, k, rollout.times[k], x, step, dyn, final=k == last))
    return pd.DataFrame(rows)


def save_run(
    out_dir: str | os.PathLike[str],
    scenario: ScenarioConfig,
    rollout: Rollout,
    controllers: dict[str, Controller],
    summary: dict[str, Any],
    audit: bool = True,
) -> dict[str, Path]:
    """Write summary.json, steps.parquet and (unless `audit` is False) one audit NPZ per agent;
    returns the paths. An earlier run's audit files in `out_dir` are removed either way, so
    that none is taken for this run's."""
    out = Path(out_dir)
    paths = {"summary": out / "summary.json", "steps": out / "steps.parquet"}
    full = {**summary, "scenario": scenario.model_dump(mode="json"), "versions": versions()}
    atomic_write(paths["summary"], lambda p: p.write_text(json.dumps(full, indent=2)))
    table = _step_table(rollout, controllers)
    atomic_write(paths["steps"], lambda p: table.to_parquet(p, index=False))
    for stale in out.glob("audit_*.npz"):
        stale.unlink()
    for agent_id, controller in (controllers if audit else {}).items():
        arrays = audit_arrays(agent_id, rollout, controller)
        path = out / f"audit_{agent_id}.npz"
        atomic_write(path, partial(_savez, arrays=arrays))
        paths[f"audit_{agent_id}"] = path
    return paths


def _savez(path: Path, arrays: dict[str, Any]) -> None:
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def load_summary(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The summary.json of a run directory."""
    path = Path(run_dir) / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir} is not a run directory (no summary.json)")
    return json.loads(path.read_text())


def load_audit(run_dir: str | os.PathLike[str], agent_id: str) -> dict[str, FloatArray]:
    """The audit arrays of one agent; never unpickles."""
    path = Path(run_dir) / f"audit_{agent_id}.npz"
    if not path.is_file():
        available = sorted(p.stem.removeprefix("audit_") for p in Path(run_dir).glob("audit_*.npz"))
        if available:
            raise FileNotFoundError(
                f"no audit record for agent '{agent_id}' (available: {available})"
            )
        # None at all: the run was saved without them (--no-audit), or they were left out of a
        # committed copy for their size; the scenario in summary.json makes them again.
        raise FileNotFoundError(
            f"no audit record for agent '{agent_id}': {run_dir} has none (a run saved with "
            "--no-audit, or a copy without its audit_<agent>.npz files); `riskmpc run` on its "
            "scenario (summary.json's scenario and command) records them again"
        )
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
