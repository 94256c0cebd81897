"""Commands on what runs and experiments wrote: replay, calibrate, recover, plot, render,
export, report, and the scenario schema."""

from __future__ import annotations

import json
import shlex
import sys
from importlib import metadata
from pathlib import Path
from typing import Annotated

import typer

from riskmpc.cli.common import console, fail
from riskmpc.cli.printers import print_calibration, print_radius


def replay(
    run_dir: Annotated[Path, typer.Argument(help="A run directory written by `riskmpc run`.")],
    agent: Annotated[str, typer.Option(help="Agent id.")],
    step: Annotated[int, typer.Option(help="Control step index.")],
) -> None:
    """Re-solve one recorded step and report the difference from the record."""
    from riskmpc.records.replay import replay_step

    try:
        result = replay_step(run_dir, agent, step)
    except (FileNotFoundError, ValueError) as exc:
        raise fail(exc) from None
    console.print_json(json.dumps(result.__dict__))


def calibrate(
    run_dirs: Annotated[list[Path], typer.Argument(help="Run directories with audit records.")],
    band: Annotated[
        float, typer.Option(min=0.0, help="Near-active: nominal slack at planning below this [m].")
    ] = 0.5,
    out: Annotated[
        Path | None, typer.Option("--out", help="Also write the per-step table as CSV.")
    ] = None,
    radius: Annotated[
        Path | None,
        typer.Option(
            help="Also measure the Wasserstein radius the guarantee needs per step l, against "
            "the theta in force: write this CSV and its figure (.png, .svg) beside it."
        ),
    ] = None,
    beta: Annotated[
        float, typer.Option(min=0.0, max=1.0, help="--radius: 1 - the radius' confidence.")
    ] = 0.05,
    draws: Annotated[
        int, typer.Option(min=1, help="--radius: i.i.d. banks drawn per neighbour and step.")
    ] = 200,
) -> None:
    """Measure alpha out of sample: how often plans came closer than d_min to where the
    neighbours really were, per horizon step l, against alpha (and the empirical CVaR)."""
    import pandas as pd

    from riskmpc.experiments.calibration import calibration_instances, calibration_table

    try:
        instances = pd.concat([calibration_instances(r) for r in run_dirs], ignore_index=True)
    except (FileNotFoundError, ValueError) as exc:
        raise fail(exc) from None
    if instances.empty:
        raise fail(ValueError("RUN_DIRS: no certified plan with a neighbour in these runs"))
    per_step = calibration_table(instances, band)
    overall = calibration_table(instances, band, by_step=False).iloc[0]
    print_calibration(per_step, overall, band)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        per_step.to_csv(out, index=False)
        console.print(f"wrote {out}")
    if radius is not None:
        _radius(run_dirs, radius, beta, draws)


def _radius(run_dirs: list[Path], out: Path, beta: float, draws: int) -> None:
    """`calibrate --radius`: the radius table, printed and written with its figure."""
    from rich.progress import Progress

    from riskmpc.experiments.wasserstein_radius import radius_table
    from riskmpc.plotting.saving import save_figure
    from riskmpc.plotting.sweeps import radius_by_step_figure
    from riskmpc.records.run_dir import versions

    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("Wasserstein radii", total=None)
        try:
            table = radius_table(
                run_dirs,
                beta,
                draws,
                progress=lambda done, total: bar.update(task, completed=done, total=total),
            )
        except (FileNotFoundError, ValueError) as exc:
            raise fail(exc) from None
    print_radius(table, beta)
    out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out, index=False)
    meta = {
        "command": shlex.join(["riskmpc", *sys.argv[1:]]),
        "run_dirs": [str(r) for r in run_dirs],
        "beta": beta,
        "draws": draws,
        "seed": 0,
        "versions": {**versions(), "pot": metadata.version("pot")},
    }
    out.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    figures = save_figure(radius_by_step_figure(table), out.with_suffix(""))
    console.print(f"wrote {out}, {out.with_suffix('.json')}, " + ", ".join(map(str, figures)))


def schema(
    out: Annotated[
        Path | None, typer.Option("--out", help="JSON file to write; default: stdout.")
    ] = None,
) -> None:
    """Write the scenario file's JSON Schema (from the validated settings), for editors.

    A scenario whose first line is `# yaml-language-server: $schema=<path to the schema>` is
    then checked and completed as it is typed (VS Code's YAML extension, any YAML language
    server).
    """
    from riskmpc.cli.scenario import write_text
    from riskmpc.config import scenario_json_schema

    write_text(json.dumps(scenario_json_schema(), indent=2) + "\n", out)


def recover(
    run_dir: Annotated[Path, typer.Argument(help="The run directory of a killed run.")],
) -> None:
    """Write steps.parquet, summary.json and the figures of a run that was killed (SIGKILL, the
    OOM killer, a power cut), from its journal: the run up to its last segment."""
    from riskmpc.plotting import plot_run
    from riskmpc.records.journal import recover as recover_run

    try:
        summary = recover_run(run_dir)
    except (FileNotFoundError, ValueError) as exc:
        raise fail(exc) from None
    figures = plot_run(run_dir)
    reached = sum(a["time_to_goal_s"] is not None for a in summary["agents"].values())
    certified = summary["certified_share"]
    console.print(
        f"recovered {run_dir}/ up to t = {summary['duration_s']:.2f} s: "
        f"{reached} of {len(summary['agents'])} goals reached, closest centres "
        f"{summary['min_center_distance_m']:.3f} m, lowest {summary['min_altitude_m']:.3f} m, "
        + ("no step recorded" if certified is None else f"{100 * certified:.1f} % certified")
    )
    console.print(f"wrote {run_dir}/: summary.json, steps.parquet")
    for files in figures.values():
        console.print(f"figure: {files[0]}")


def plot(run_dir: Annotated[Path, typer.Argument(help="A run directory.")]) -> None:
    """Re-draw the figures of a run directory from its files."""
    from riskmpc.plotting import plot_run

    try:
        figures = plot_run(run_dir)
    except FileNotFoundError as exc:
        raise fail(exc) from None
    for files in figures.values():
        console.print(f"figure: {files[0]}")


def render(
    run_dir: Annotated[Path, typer.Argument(help="A run directory (either plant).")],
    out: Annotated[
        Path | None, typer.Option(help="GIF or MP4 to write; default RUN_DIR/run.gif.")
    ] = None,
    width: Annotated[int, typer.Option(min=16, max=3840, help="Frame width [px].")] = 640,
    height: Annotated[int, typer.Option(min=16, max=2160, help="Frame height [px].")] = 360,
) -> None:
    """Animate a run in the MuJoCo scene (robots, shapes, plans, floor): one frame per period."""
    from riskmpc.sim.mujoco_render import render_run

    try:
        path = render_run(run_dir, out, width, height)
    except (FileNotFoundError, ImportError, ValueError, RuntimeError) as exc:
        # RuntimeError: no OpenGL for MUJOCO_GL (egl needs libegl1 libegl-mesa0 libgl1-mesa-dri).
        raise fail(exc) from None
    console.print(f"video: {path}")


def export(
    run_dir: Annotated[Path, typer.Argument(help="A run directory written by `riskmpc run`.")],
    rosbag2: Annotated[
        Path, typer.Option("--rosbag2", help="The rosbag2 directory to write (must not exist).")
    ],
) -> None:
    """Write a run as a rosbag2 (MCAP, CDR): odometry, plans, commands, /tf and shape markers,
    for `ros2 bag play` and Foxglove (needs the ros2 extra)."""
    try:
        from riskmpc.ros2.bag import export_rosbag2

        written = export_rosbag2(run_dir, rosbag2)
    except ImportError as exc:
        hint = f"export needs the ros2 extra: pip install 'riskmpc[ros2]' ({exc})"
        raise fail(ImportError(hint)) from None
    except (FileNotFoundError, FileExistsError, ValueError) as exc:
        raise fail(exc) from None
    total = sum(written.messages.values())
    plans = (
        "no plans (the run has neither flight.mcap nor audit records)"
        if written.plans_from == "none"
        else f"plans from {written.plans_from}"
    )
    console.print(
        f"wrote {written.path}/: {total} messages on {len(written.messages)} topics, {plans}"
    )


def report(
    results: Annotated[
        list[Path],
        typer.Argument(help="Experiment folders, or folders holding them (e.g. the --out DIR)."),
    ],
    out: Annotated[Path, typer.Option("--out", help="Folder for report.html and report.md.")] = (
        Path("runs/report")
    ),
) -> None:
    """Build one self-contained HTML report (and a Markdown twin) of finished experiments."""
    from riskmpc.experiments.report import build_report

    try:
        written = build_report(results, out)
    except (FileNotFoundError, ValueError) as exc:
        raise fail(exc) from None
    console.print(f"wrote {written['html']} and {written['markdown']}")
