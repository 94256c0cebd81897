"""One run, from scenario to disk: the runtime seam and the run's records.

`run` dispatches on the runtime (lockstep in this process, or zenoh: a process per robot),
and `record` writes what every caller writes after a run: the summary (the run's metrics, its
wall time, its runtime record and the command line), steps.parquet, the audit record and, when
asked, the flight log. `riskmpc run`, the experiments' single runs and the sweeps all go through
them; `riskmpc run` adds the journal and the figures.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from riskmpc.config import ScenarioConfig
from riskmpc.records.metrics import summarize
from riskmpc.records.run_dir import save_run
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.runtime.result import PeriodHook, RunResult

__all__ = ["RUNTIMES", "record", "run"]

RUNTIMES = ("lockstep", "zenoh")


def run(
    scenario: ScenarioConfig,
    runtime: str = "lockstep",
    *,
    faults: Any = None,
    remote: Sequence[str] = (),
    on_step: Callable[[int, float], None] | None = None,
    stop: Callable[[], bool] | None = None,
    on_period: PeriodHook | None = None,
) -> RunResult:
    """Run a scenario on one of `RUNTIMES` (the zenoh runtime's result adds its record in
    `runtime`). `faults` and `remote` are the zenoh runtime's only.

    Raises:
        ValueError: An unknown runtime, or faults or remote agents asked of lockstep.
    """
    if runtime == "zenoh":
        from riskmpc.runtime.launch import run_zenoh

        return run_zenoh(
            scenario,
            faults,
            on_step=on_step,
            remote=tuple(remote),
            stop=stop,
            on_period=on_period,
        )
    if runtime != "lockstep":
        raise ValueError(f"runtime: '{runtime}' is not one of {RUNTIMES}")
    if faults is not None or remote:
        raise ValueError("faults, remote: only for the zenoh runtime")
    return run_scenario(scenario, on_step=on_step, stop=stop, on_period=on_period)


def record(
    out_dir: str | os.PathLike[str],
    scenario: ScenarioConfig,
    result: RunResult,
    command: str,
    *,
    audit: bool = True,
    flight: bool = True,
) -> tuple[dict[str, Any], dict[str, Path]]:
    """Write a finished run's records into `out_dir` (`riskmpc.records.run_dir.save_run`), and with
    `flight` its flight.mcap when the runtime extra is installed; (the summary, the paths)."""
    summary = summarize(result.rollout)
    summary["wall_time_s"] = result.wall_time_s
    summary["runtime"] = result.runtime
    summary["command"] = command
    out = Path(out_dir)
    paths = save_run(out, scenario, result.rollout, result.controllers, summary, audit=audit)
    if flight and _flight_extra():
        from riskmpc.records.flight import write_flight

        dynamics = next(iter(result.controllers.values())).dynamics
        write_flight(out / "flight.mcap", scenario, result.rollout, dynamics)
        paths["flight"] = out / "flight.mcap"
    return summary, paths


def _flight_extra() -> bool:
    try:
        import mcap  # noqa: F401
        import msgspec  # noqa: F401
    except ImportError:
        return False
    return True
