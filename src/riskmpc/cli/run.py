"""`riskmpc run`: one closed-loop run, in-process or over Zenoh, saved whatever its end."""

from __future__ import annotations

import contextlib
import shlex
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from riskmpc.cli.common import console, err_console, fail, parse_set
from riskmpc.cli.options import (
    AlphaOption,
    AuditOption,
    FaultOption,
    HorizonOption,
    InsecureOption,
    ModeOption,
    NoiseOption,
    ProgressOption,
    RemoteOption,
    Ros2Option,
    RunOutOption,
    RuntimeKind,
    RuntimeOption,
    SamplesOption,
    ScenarioArgument,
    SeedOption,
    SetOption,
    SettingOption,
    ThetaOption,
    TlsDirOption,
)
from riskmpc.cli.printers import print_summary
from riskmpc.cli.zenoh import runtime_extra
from riskmpc.config import ScenarioConfig, ScenarioError, load_scenario
from riskmpc.memory import check_fits
from riskmpc.types import ExitStatus


def run(
    scenario: ScenarioArgument,
    out: RunOutOption = Path("runs/run"),
    mode: ModeOption = None,
    setting: SettingOption = None,
    alpha: AlphaOption = None,
    theta: ThetaOption = None,
    samples: SamplesOption = None,
    horizon: HorizonOption = None,
    noise: NoiseOption = None,
    seed: SeedOption = None,
    set_: SetOption = None,
    progress: ProgressOption = True,
    runtime: RuntimeOption = RuntimeKind.LOCKSTEP,
    fault: FaultOption = None,
    remote: RemoteOption = None,
    audit: AuditOption = True,
    ros2: Ros2Option = False,
    tls_dir: TlsDirOption = None,
    insecure: InsecureOption = False,
) -> None:
    """Run one closed-loop scenario and write its figures, summary and audit record."""
    flags = {
        "risk.mode": mode.value if mode else None,
        "prediction.setting": setting.value if setting else None,
        "risk.alpha": alpha,
        "risk.theta": theta,
        "risk.n_samples": samples,
        "mpc.horizon": horizon,
        "noise.observation_std": noise,
        "noise.prediction_std": noise,
        "seed": seed,
        "runtime.ros2": True if ros2 else None,
        "runtime.tls_dir": str(tls_dir.resolve()) if tls_dir is not None else None,
        "runtime.insecure": True if insecure else None,
    }
    zenoh = runtime is RuntimeKind.ZENOH
    try:
        overrides = {k: v for k, v in flags.items() if v is not None}
        overrides.update(parse_set(set_ or []))
        config = load_scenario(scenario, overrides)
        check_fits(config, audit, len(config.agents) + 1 if zenoh else 1)
    except ScenarioError as exc:
        raise fail(exc) from None
    if (fault or remote or config.runtime.ros2 or tls_dir or insecure) and not zenoh:
        raise fail(
            ValueError(
                "only with --runtime zenoh: --fault, --remote, --ros2, --tls-dir, --insecure"
            )
        )
    result, summary, paths = _execute(config, runtime, out, fault, remote, audit, progress)
    _report(config, out, result, summary, paths, audit)


def _execute(
    config: ScenarioConfig,
    runtime: RuntimeKind,
    out: Path,
    fault: list[str] | None,
    remote: list[str] | None,
    audit: bool,
    progress: bool,
) -> tuple[Any, dict[str, Any], dict[str, Path]]:
    """The run, journalled as it goes and recorded at its end: (result, summary, paths)."""
    from riskmpc import pipeline
    from riskmpc.records.journal import Journal
    from riskmpc.records.run_dir import versions
    from riskmpc.runner import make_dynamics

    bar = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("t = {task.completed:.1f} / {task.total:.0f} s simulated"),
        TimeElapsedColumn(),
        console=err_console,
        disable=not progress or not err_console.is_terminal,
        transient=True,
    )
    command = shlex.join(["riskmpc", *sys.argv[1:]])
    journal = Journal(out, config, command, make_dynamics(config.model), versions())
    try:
        faults = None
        if runtime is RuntimeKind.ZENOH:
            runtime_extra()
            from riskmpc.runtime.faults import parse_faults

            faults = parse_faults(fault or [], [a.id for a in config.agents])
        with bar, _stop_on_signals() as stop:
            task = bar.add_task(config.name, total=config.sim.t_final)
            result = pipeline.run(
                config,
                runtime.value,
                faults=faults,
                remote=remote or [],
                on_step=lambda k, t: bar.update(task, completed=t),
                stop=stop,
                on_period=journal.period,
            )
    # ValueError: e.g. a bad --fault or a linear solver IPOPT cannot load on this machine;
    # RuntimeError: the world process ended without a result.
    except (ValueError, ImportError, RuntimeError) as exc:  # also a missing extra
        journal.flush()
        if journal.segments:  # the world process died mid-run: its periods are in the journal
            hint = f"{exc}; the run up to then: riskmpc recover {out}"
            raise fail(RuntimeError(hint)) from None
        journal.discard()
        raise fail(exc) from None
    summary, paths = pipeline.record(out, config, result, command, audit=audit)
    journal.discard()  # the full records are on disk
    return result, summary, paths


def _report(
    config: ScenarioConfig,
    out: Path,
    result: Any,
    summary: dict[str, Any],
    paths: dict[str, Path],
    audit: bool,
) -> None:
    """Draw the figures and print the outcome; a run that ended in an error exits non-zero."""
    from riskmpc.plotting import plot_run

    flight = (
        ", flight.mcap"
        if "flight" in paths
        else " (no flight.mcap: pip install 'riskmpc[runtime]')"
    )
    figures = plot_run(out)
    if result.rollout.error is not None:
        # The run is saved up to the period that failed (or was stopped); say so in one line,
        # and fail (130 for a signal, as shells do).
        stopped = result.rollout.exit_status is ExitStatus.INTERRUPTED
        err_console.print(
            f"[bold red]{'interrupted' if stopped else 'error'}:[/] the run ended at "
            f"t = {summary['duration_s']:.1f} s: {escape(result.rollout.error)} (recorded up "
            f"to then in {out}/)"
        )
        raise typer.Exit(code=130 if stopped else 1)
    print_summary(config.name, summary)
    audits = ", audit_<agent>.npz" if audit else ""
    console.print(f"wrote {out}/: summary.json, steps.parquet{audits}{flight}")
    for files in figures.values():
        console.print(f"figure: {files[0]}")


@contextlib.contextmanager
def _stop_on_signals() -> Iterator[Callable[[], bool]]:
    """While inside: SIGINT (Ctrl-C) or SIGTERM asks the run to end after its current period,
    so that what it recorded is saved (yields the question); a second signal ends it at once."""
    stop = threading.Event()
    defaults: dict[signal.Signals, Callable[[int, Any], Any] | signal.Handlers] = {
        signal.SIGINT: signal.default_int_handler,
        signal.SIGTERM: signal.SIG_DFL,
    }

    def request_stop(signum: int, frame: Any) -> None:
        stop.set()
        signal.signal(signum, defaults[signal.Signals(signum)])

    previous = {s: signal.signal(s, request_stop) for s in defaults}
    try:
        yield stop.is_set
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
