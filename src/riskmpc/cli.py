"""`riskmpc` command line: a thin layer that loads, overrides, dispatches and prints."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
import yaml
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from riskmpc.config import ScenarioError, load_scenario
from riskmpc.types import Mode, Setting

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Data-driven distributionally robust CVaR MPC for multi-robot navigation.",
)
console = Console()
err_console = Console(stderr=True)


def _parse_set(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        if "=" not in item:
            raise ScenarioError("--set", [f"'{item}' is not of the form section.field=value"])
        key, raw = item.split("=", 1)
        out[key.strip()] = yaml.safe_load(raw)
    return out


def _fail(exc: Exception) -> typer.Exit:
    err_console.print(f"[bold red]error:[/] {exc}")
    return typer.Exit(code=2)


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    out: Annotated[Path, typer.Option("--out", help="Run directory to write.")] = Path("runs/run"),
    mode: Annotated[Mode | None, typer.Option(help="Collision constraint.")] = None,
    setting: Annotated[Setting | None, typer.Option(help="Prediction setting.")] = None,
    alpha: Annotated[float | None, typer.Option(help="CVaR level alpha in (0, 1).")] = None,
    theta: Annotated[float | None, typer.Option(help="Wasserstein radius theta >= 0 [m].")] = None,
    samples: Annotated[int | None, typer.Option(help="Error samples N_s >= 1.")] = None,
    horizon: Annotated[int | None, typer.Option(help="Horizon T >= 1 [steps].")] = None,
    noise: Annotated[
        float | None, typer.Option(help="Std of perception and prediction noise [m].")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of every random stream.")] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Any setting as section.field=value (repeatable)."),
    ] = None,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
) -> None:
    """Run one closed-loop scenario and write its figures, summary and audit record."""
    from riskmpc.plotting import plot_run
    from riskmpc.record import save_run
    from riskmpc.runner import run_scenario
    from riskmpc.sim.metrics import summarize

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
    }
    try:
        overrides = {k: v for k, v in flags.items() if v is not None}
        overrides.update(_parse_set(set_ or []))
        config = load_scenario(scenario, overrides)
    except ScenarioError as exc:
        raise _fail(exc) from None

    bar = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("t = {task.completed:.1f} / {task.total:.0f} s simulated"),
        TimeElapsedColumn(),
        console=err_console,
        disable=not progress or not err_console.is_terminal,
        transient=True,
    )
    with bar:
        task = bar.add_task(config.name, total=config.sim.t_final)
        result = run_scenario(config, on_step=lambda k, t: bar.update(task, completed=t))
    summary = summarize(result.rollout)
    summary["wall_time_s"] = result.wall_time_s
    summary["command"] = shlex.join(["riskmpc", *sys.argv[1:]])
    paths = save_run(out, config, result.rollout, result.controllers, summary)
    figures = plot_run(out)
    _print_summary(config.name, summary)
    console.print(f"wrote {out}/: summary.json, steps.parquet, audit_<agent>.npz")
    for files in figures.values():
        console.print(f"figure: {files[0]}")
    del paths


def _print_summary(name: str, summary: dict[str, Any]) -> None:
    table = Table(title=f"{name}: {summary['exit_status']}", show_header=True)
    for column in ("agent", "time to goal [s]", "path [m]", "solve median / p95 [ms]", "fallbacks"):
        table.add_column(column)
    for agent_id, a in summary["agents"].items():
        goal = a["time_to_goal_s"]
        st = a["solve_time"]
        table.add_row(
            agent_id,
            "-" if goal is None else f"{goal:.1f}",
            f"{a['path_length_m']:.2f}",
            f"{st['median_ms']:.1f} / {st['p95_ms']:.1f}",
            str(a["fallbacks"]),
        )
    console.print(table)
    console.print(
        f"collision: {summary['collision']}   "
        f"min point-to-shape: {summary['min_point_to_shape_m']:.3f} m   "
        f"min centre-to-centre: {summary['min_center_distance_m']:.3f} m   "
        f"wall time: {summary['wall_time_s']:.1f} s"
    )


@app.command()
def replay(
    run_dir: Annotated[Path, typer.Argument(help="A run directory written by `riskmpc run`.")],
    agent: Annotated[str, typer.Option(help="Agent id.")],
    step: Annotated[int, typer.Option(help="Control step index.")],
) -> None:
    """Re-solve one recorded step and report the difference from the record."""
    from riskmpc.replay import replay_step

    try:
        result = replay_step(run_dir, agent, step)
    except (FileNotFoundError, ValueError) as exc:
        raise _fail(exc) from None
    console.print_json(json.dumps(result.__dict__))


@app.command()
def plot(run_dir: Annotated[Path, typer.Argument(help="A run directory.")]) -> None:
    """Re-draw the figures of a run directory from its files."""
    from riskmpc.plotting import plot_run

    try:
        figures = plot_run(run_dir)
    except FileNotFoundError as exc:
        raise _fail(exc) from None
    for files in figures.values():
        console.print(f"figure: {files[0]}")


if __name__ == "__main__":
    app()
