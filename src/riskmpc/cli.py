"""`riskmpc` command line: a thin layer that loads, overrides, dispatches and prints."""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import json
import math
import os
import re
import shlex
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
import yaml
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from riskmpc.commands import scenario as scenario_commands
from riskmpc.config import ScenarioError, load_scenario
from riskmpc.memory import check_fits
from riskmpc.types import ExitStatus, Mode, Setting

app = typer.Typer(
    add_completion=False,
    # Plain help: rich markup would eat the units in brackets ([m]) and label flags <bool>.
    rich_markup_mode=None,
    no_args_is_help=True,
    help="Data-driven distributionally robust CVaR MPC for multi-robot navigation.",
)
app.add_typer(scenario_commands.app, name="scenario")
# Tables stay readable in logs and CI, where rich would otherwise assume 80 columns.
console = Console(width=None if sys.stdout.isatty() else 140)
err_console = Console(stderr=True)
_EXPONENT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _number(value: Any) -> Any:
    """YAML 1.1 reads 1e-3 as a string; settings and sweeps need it as a number."""
    return float(value) if isinstance(value, str) and _EXPONENT.fullmatch(value) else value


def _parse_set(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        if "=" not in item:
            raise ScenarioError("--set", [f"'{item}' is not of the form section.field=value"])
        key, raw = item.split("=", 1)
        out[key.strip()] = _number(yaml.safe_load(raw))
    return out


def _fail(exc: Exception) -> typer.Exit:
    # Escaped: messages hold brackets ("riskmpc[mujoco]", "world.obstacles[0]") rich would eat.
    err_console.print(f"[bold red]error:[/] {escape(str(exc))}")
    return typer.Exit(code=2)


class RuntimeKind(StrEnum):
    """Who carries observations and commands in `riskmpc run`."""

    LOCKSTEP = "lockstep"
    ZENOH = "zenoh"


def _runtime_extra() -> None:
    try:
        import msgspec  # noqa: F401
        import zenoh  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            f"the zenoh runtime needs its extra: pip install 'riskmpc[runtime]' ({exc})"
        ) from None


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
    runtime: Annotated[
        RuntimeKind, typer.Option(help="lockstep (in-process) or zenoh (a process per agent).")
    ] = RuntimeKind.LOCKSTEP,
    fault: Annotated[
        list[str] | None,
        typer.Option(
            "--fault",
            help="zenoh only, repeatable: drop:0.3, delay:80ms, kill:a2@3.0, restart:a2@4.0.",
        ),
    ] = None,
    remote: Annotated[
        list[str] | None,
        typer.Option(
            "--remote",
            help="zenoh only, repeatable: an agent started elsewhere with `riskmpc agent`.",
        ),
    ] = None,
    audit: Annotated[
        bool,
        typer.Option(
            help="Write the audit record (audit_<agent>.npz, for replay and the prediction "
            "error figure); about 25 MB per robot-minute at 64 robots."
        ),
    ] = True,
    ros2: Annotated[
        bool,
        typer.Option(
            "--ros2",
            help="zenoh only: also publish as ROS 2 topics over rmw_zenoh (runtime.ros2).",
        ),
    ] = False,
    tls_dir: _TlsDirOption = None,
    insecure: _InsecureOption = False,
) -> None:
    """Run one closed-loop scenario and write its figures, summary and audit record."""
    from riskmpc import pipeline
    from riskmpc.plotting import plot_run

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
    try:
        overrides = {k: v for k, v in flags.items() if v is not None}
        overrides.update(_parse_set(set_ or []))
        config = load_scenario(scenario, overrides)
        zenoh = runtime is RuntimeKind.ZENOH
        check_fits(config, audit, len(config.agents) + 1 if zenoh else 1)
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
    zenoh_only = fault or remote or config.runtime.ros2 or tls_dir or insecure
    if zenoh_only and runtime is not RuntimeKind.ZENOH:
        raise _fail(
            ValueError(
                "only with --runtime zenoh: --fault, --remote, --ros2, --tls-dir, --insecure"
            )
        )
    from riskmpc.journal import Journal
    from riskmpc.record import versions
    from riskmpc.runner import make_dynamics

    command = shlex.join(["riskmpc", *sys.argv[1:]])
    journal = Journal(out, config, command, make_dynamics(config.model), versions())
    try:
        faults = None
        if runtime is RuntimeKind.ZENOH:
            _runtime_extra()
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
            raise _fail(RuntimeError(hint)) from None
        journal.discard()
        raise _fail(exc) from None
    summary, paths = pipeline.record(out, config, result, command, audit=audit)
    journal.discard()  # the full records are on disk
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
    _print_summary(config.name, summary)
    audits = ", audit_<agent>.npz" if audit else ""
    console.print(f"wrote {out}/: summary.json, steps.parquet{audits}{flight}")
    for files in figures.values():
        console.print(f"figure: {files[0]}")


@contextlib.contextmanager
def _stop_on_signals() -> Iterator[Callable[[], bool]]:
    """While inside: SIGINT (Ctrl-C) or SIGTERM asks the run to end after its current period,
    so that what it recorded is saved (yields the question); a second signal ends it at once."""
    stop = threading.Event()
    defaults = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}

    def request_stop(signum: int, frame: Any) -> None:
        stop.set()
        signal.signal(signum, defaults[signal.Signals(signum)])

    previous = {s: signal.signal(s, request_stop) for s in defaults}
    try:
        yield stop.is_set
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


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
    plant = summary.get("plant") or {}
    lowest = plant.get("min_altitude_plant_m")
    console.print(
        f"min altitude: {summary['min_altitude_m']:.3f} m (control instants)"
        + ("" if lowest is None else f", {lowest:.3f} m (every plant step)")
    )
    if "contacts" in plant:
        c = plant["contacts"]
        console.print(
            f"physics contacts [1 ms steps]: robot-robot {c['robot_robot_steps']}, "
            f"robot-floor {c['robot_ground_steps']}, robot-obstacle {c['robot_obstacle_steps']}"
        )
    if plant.get("instability"):
        console.print(f"[red]physics unstable: {plant['instability']}[/red]")


# Security of a zenoh run (`run`, `agent`): runtime.tls_dir and runtime.insecure.
_TlsDirOption = Annotated[
    Path | None,
    typer.Option(
        "--tls-dir",
        help="zenoh: a folder of `riskmpc certs`; mutual TLS and an access-control list "
        "between every process (runtime.tls_dir).",
    ),
]
_InsecureOption = Annotated[
    bool,
    typer.Option(
        "--insecure",
        help="zenoh: allow listening off loopback without TLS (runtime.insecure).",
    ),
]
# `--set` of the commands that join a zenoh run (`agent`, `ros1-bridge`).
_SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="Any setting as section.field=value (repeatable)."),
]


def _security_settings(tls_dir: Path | None, insecure: bool) -> list[str]:
    """--tls-dir and --insecure as --set items."""
    items = [f"runtime.tls_dir={tls_dir.resolve()}"] if tls_dir is not None else []
    return items + (["runtime.insecure=true"] if insecure else [])


def _named_run(scenario: Path, run_name: str, set_: list[str]) -> Any:
    """The scenario of a zenoh run that other processes join by its name (`--run`)."""
    config = load_scenario(scenario, {**_parse_set(set_), "runtime.run_name": run_name})
    if not config.runtime.run_name:
        raise ValueError("--run: the run's name must not be empty")
    return config


def _print_counters(report: dict[str, Any], topics: dict[str, Any]) -> None:
    """A process's counters as JSON, each topic's latencies cut down to their median."""
    for topic in topics.values():
        latency = topic.pop("latency_ms")
        topic["latency_p50_ms"] = sorted(latency)[len(latency) // 2] if latency else None
    console.print_json(json.dumps(report))


@app.command()
def agent(
    scenario: Annotated[Path, typer.Argument(help="The scenario the world runs (same --set).")],
    agent_id: Annotated[str, typer.Option("--id", help="Which agent of the scenario.")],
    connect: Annotated[str, typer.Option(help="The world's endpoint, e.g. tcp/10.0.0.1:7447.")],
    run_name: Annotated[str, typer.Option("--run", help="The run's runtime.run_name.")],
    listen: Annotated[
        str | None,
        typer.Option(
            help="Endpoint this agent listens on (peers connect to it); default "
            "tcp/127.0.0.1:0, tls/127.0.0.1:0 with --tls-dir."
        ),
    ] = None,
    ros2: Annotated[
        bool, typer.Option("--ros2", help="Also publish as ROS 2 topics (runtime.ros2).")
    ] = False,
    tls_dir: _TlsDirOption = None,
    insecure: _InsecureOption = False,
    odom_from_ros2: Annotated[
        bool,
        typer.Option(
            "--odom-from-ros2",
            help="Take this agent's odometry from the ROS 2 topic /riskmpc/<id>/odom_in "
            "(nav_msgs/msg/Odometry over rmw_zenoh); implies --ros2.",
        ),
    ] = False,
    set_: _SetOption = None,
) -> None:
    """Run one agent of a zenoh run in this process, e.g. on another machine (see --remote)."""
    try:
        _runtime_extra()
        from riskmpc.runtime.faults import Faults
        from riskmpc.runtime.node import NodeSpec, run_standalone

        extra = ["runtime.ros2=true"] if ros2 or odom_from_ros2 else []
        extra += _security_settings(tls_dir, insecure)
        config = _named_run(scenario, run_name, [*(set_ or []), *extra])
        scheme = "tls" if config.runtime.tls_dir else "tcp"
        ids = [a.id for a in config.agents]
        if agent_id not in ids:
            raise ValueError(f"--id: unknown agent '{agent_id}' (agents: {ids})")
        if config.runtime.ros2:
            from riskmpc.ros2.mirror import check_ros2

            check_ros2(config)
        spec = NodeSpec(
            config.model_dump(mode="json"),
            agent_id,
            config.runtime.run_name,
            listen or f"{scheme}/127.0.0.1:0",
            (connect,),
            Faults(),
            odom_from_ros2=odom_from_ros2,
        )
        report = dataclasses.asdict(run_standalone(spec))
    except (ValueError, ImportError, RuntimeError) as exc:
        raise _fail(exc) from None
    _print_counters(report, report["topics"])


@app.command("ros1-bridge")
def ros1_bridge(
    scenario: Annotated[Path, typer.Argument(help="The run's scenario (same --set values).")],
    run_name: Annotated[str, typer.Option("--run", help="The run's runtime.run_name.")],
    connect: Annotated[
        list[str] | None,
        typer.Option(help="Zenoh endpoint to connect to: the world's, or an agent's (repeatable)."),
    ] = None,
    listen: Annotated[
        str, typer.Option(help="Zenoh endpoint the bridge listens on (agents may connect to it).")
    ] = "tcp/127.0.0.1:0",
    odom_from_ros: Annotated[
        str,
        typer.Option(
            help="Comma-separated agents whose odometry comes from /riskmpc/<agent>/odom_in."
        ),
    ] = "",
    master_uri: Annotated[
        str | None,
        typer.Option(help="ROS master; default $ROS_MASTER_URI, else http://127.0.0.1:11311."),
    ] = None,
    set_: _SetOption = None,
) -> None:
    """Mirror a zenoh run's odometry, plans and commands onto ROS 1 topics (and odometry back)."""
    try:
        _runtime_extra()
        from riskmpc.ros1.env import exec_under_ros_python, rospy_importable

        config = _named_run(scenario, run_name, set_ or [])
        ids = [a.id for a in config.agents]
        from_ros = tuple(a.strip() for a in odom_from_ros.split(",") if a.strip())
        unknown = [a for a in from_ros if a not in ids]
        if unknown:
            raise ValueError(f"--odom-from-ros: unknown agents {unknown} (agents: {ids})")
        uri = master_uri or os.environ.get("ROS_MASTER_URI") or "http://127.0.0.1:11311"
        if not rospy_importable():
            args = [str(scenario), "--run", run_name, f"--listen={listen}"]
            args += [f"--connect={c}" for c in connect or []]
            args += [f"--odom-from-ros={odom_from_ros}", f"--master-uri={uri}"]
            exec_under_ros_python(["ros1-bridge", *args, *(f"--set={s}" for s in set_ or [])])
        from riskmpc.ros1.bridge import BridgeSpec, run_standalone

        spec = BridgeSpec(
            config.model_dump(mode="json"),
            config.runtime.run_name,
            listen,
            tuple(connect or ()),
            from_ros,
            uri,
        )
        report = dataclasses.asdict(run_standalone(spec))
    except (ValueError, ImportError, RuntimeError) as exc:  # no ROS environment, no master
        raise _fail(exc) from None
    _print_counters(report, report["zenoh"])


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
def calibrate(
    run_dirs: Annotated[list[Path], typer.Argument(help="Run directories with audit records.")],
    band: Annotated[
        float, typer.Option(min=0.0, help="Near-active: nominal slack at planning below this [m].")
    ] = 0.5,
    out: Annotated[
        Path | None, typer.Option("--out", help="Also write the per-step table as CSV.")
    ] = None,
) -> None:
    """Measure alpha out of sample: how often plans came closer than d_min to where the
    neighbours really were, per horizon step l, against alpha (and the empirical CVaR)."""
    import pandas as pd

    from riskmpc.experiments.calibration import calibration_instances, calibration_table

    try:
        instances = pd.concat([calibration_instances(r) for r in run_dirs], ignore_index=True)
    except (FileNotFoundError, ValueError) as exc:
        raise _fail(exc) from None
    if instances.empty:
        raise _fail(ValueError("RUN_DIRS: no certified plan with a neighbour in these runs"))
    per_step = calibration_table(instances, band)
    overall = calibration_table(instances, band, by_step=False).iloc[0]
    table = Table(
        title=f"Out-of-sample violations of the near-active constraints (slack < {band} m)"
    )
    for column in (
        "l",
        "n",
        "P(F>0)",
        "95 % interval",
        "CVaR_α(F) [m]",
        "P(F>0) realised",
        "holds",
    ):
        table.add_column(column)
    for _, r in per_step.iterrows():
        table.add_row(
            str(int(r["l"])),
            str(int(r["n"])),
            f"{r['rate']:.3f}",
            f"[{r['rate_low']:.3f}, {r['rate_high']:.3f}]",
            f"{r['cvar_plan_m']:+.3f}",
            f"{r['rate_real']:.3f}",
            "yes" if r["promise_holds"] else "no",
        )
    console.print(table)
    console.print(
        f"all steps: {int(overall['n'])} near-active instances, P(F>0) = {overall['rate']:.3f} "
        f"[{overall['rate_low']:.3f}, {overall['rate_high']:.3f}] against alpha = "
        f"{overall['alpha']:g}; CVaR_alpha(F) = {overall['cvar_plan_m']:+.3f} m (promise: <= 0)"
    )
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        per_step.to_csv(out, index=False)
        console.print(f"wrote {out}")


@app.command()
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
    from riskmpc.commands.scenario import write_text
    from riskmpc.config import scenario_json_schema

    write_text(json.dumps(scenario_json_schema(), indent=2) + "\n", out)


@app.command()
def certs(
    scenario: Annotated[Path, typer.Argument(help="The run's scenario: its agents get one each.")],
    out: Annotated[Path, typer.Option("--out", help="Folder to write (runtime.tls_dir).")],
    days: Annotated[int, typer.Option(help="Validity [days].", min=1, max=3650)] = 365,
    set_: _SetOption = None,
) -> None:
    """Write a CA and a certificate and key for the world and every agent of a scenario, for
    mutually authenticated zenoh runs (--tls-dir); the CA's key is not kept."""
    try:
        from riskmpc.runtime.security import WORLD, make_certificates

        config = load_scenario(scenario, _parse_set(set_ or []))
        names = [WORLD, *(a.id for a in config.agents)]
        written = make_certificates(out, names, days)
    except ScenarioError as exc:
        raise _fail(exc) from None
    except (FileExistsError, ImportError) as exc:
        raise _fail(exc) from None
    console.print(f"wrote {len(written)} files to {out}/: ca.pem and {len(names)} key pairs")
    console.print(f"use: riskmpc run {scenario} --runtime zenoh --tls-dir {out}")


@app.command()
def recover(
    run_dir: Annotated[Path, typer.Argument(help="The run directory of a killed run.")],
) -> None:
    """Write steps.parquet, summary.json and the figures of a run that was killed (SIGKILL, the
    OOM killer, a power cut), from its journal: the run up to its last segment."""
    from riskmpc.journal import recover as recover_run
    from riskmpc.plotting import plot_run

    try:
        summary = recover_run(run_dir)
    except (FileNotFoundError, ValueError) as exc:
        raise _fail(exc) from None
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


@app.command()
def render(
    run_dir: Annotated[Path, typer.Argument(help="A run directory (either backend).")],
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
        raise _fail(exc) from None
    console.print(f"video: {path}")


class SweepBackend(StrEnum):
    """Where `riskmpc sweep` runs."""

    LOCAL = "local"
    RAY = "ray"


# Options shared by `sweep` and `experiment`.
_BackendOption = Annotated[SweepBackend, typer.Option(help="Where the runs execute.")]
_AddressOption = Annotated[
    str | None, typer.Option(help="Ray cluster address; default: a new local instance.")
]
_WorkersOption = Annotated[
    int | None, typer.Option(min=1, help="Local worker processes; default: one per core.")
]


def _parse_grid(items: list[str]) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key or not raw.strip():
            raise ScenarioError("--grid", [f"'{item}' is not of the form section.field=v1,v2,..."])
        if key in out:
            raise ScenarioError("--grid", [f"'{key}' is given twice; list all its values once"])
        try:
            values = yaml.safe_load(f"[{raw}]")
        except yaml.YAMLError as exc:
            raise ScenarioError(
                "--grid", [f"'{item}': not a comma-separated list ({exc})"]
            ) from None
        out[key] = [_number(v) for v in values]
    return out


@app.command()
def sweep(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    grid: Annotated[
        list[str] | None,
        typer.Option(
            "--grid", help="section.field=v1,v2,... (repeatable); runs = product x seeds."
        ),
    ] = None,
    seeds: Annotated[int, typer.Option(min=1, help="Seeds 0 .. N-1 at every grid point.")] = 1,
    out: Annotated[Path, typer.Option("--out", help="Sweep folder (results.parquet).")] = Path(
        "runs/sweep"
    ),
    backend: _BackendOption = SweepBackend.LOCAL,
    address: _AddressOption = None,
    workers: _WorkersOption = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Setting for every run, section.field=value (repeatable)."),
    ] = None,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
) -> None:
    """Run every grid point with every seed in parallel; re-running resumes an interrupted sweep."""
    from riskmpc.experiments import LocalBackend, RayBackend, expand_grid, run_sweep

    try:
        if backend is SweepBackend.LOCAL and address is not None:
            raise ValueError("--address: only with --backend ray")
        if backend is SweepBackend.RAY and workers is not None:
            raise ValueError("--workers: only with --backend local (Ray uses the cluster's CPUs)")
        axes = _parse_grid(grid or [])
        specs = expand_grid(scenario, axes, seeds, _parse_set(set_ or []))
        runner = LocalBackend(workers) if backend is SweepBackend.LOCAL else RayBackend(address)
        frame = run_sweep(specs, out / "results.parquet", runner, progress=progress)
    except (ValueError, ImportError) as exc:  # ScenarioError is a ValueError
        raise _fail(exc) from None
    _print_sweep(scenario.stem, frame, list(axes))
    console.print(f"wrote {out / 'results.parquet'} ({len(frame)} runs)")


def _print_sweep(name: str, frame: Any, axes: list[str]) -> None:
    failed = int(frame["error"].notna().sum())
    table = Table(title=f"{name}: {len(frame)} runs, {failed} failed")
    for column in (
        *axes,
        "runs",
        "failed",
        "collisions",
        "min point-to-shape [m]",
        "solve p95 [ms]",
    ):
        table.add_column(column)
    groups = frame.groupby(axes, sort=False, dropna=False) if axes else [((), frame)]
    for values, g in groups:
        values = values if isinstance(values, tuple) else (values,)
        table.add_row(
            *(str(v) for v in values),
            str(len(g)),
            str(int(g["error"].notna().sum())),
            str(int((g["collision"] == True).sum())),  # noqa: E712  (None on failed runs)
            f"{g['min_point_to_shape_m'].min():.3f}",
            f"{g['solve_time_p95_ms'].median():.1f}",
        )
    console.print(table)


def _ints(text: str, name: str, minimum: int = 1) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError(name, [f"'{text}' is not a comma-separated list of integers"]) from None
    if not values or min(values) < minimum:
        raise ScenarioError(name, [f"'{text}': every value must be an integer >= {minimum}"])
    return values


def _floats(text: str, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError(name, [f"'{text}' is not a comma-separated list of numbers"]) from None
    if not values or not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise ScenarioError(name, [f"'{text}': every value must be a finite number >= 0"])
    return values


@app.command()
def bench(
    scenario: Annotated[Path, typer.Option(help="Two-agent scenario.")] = Path(
        "scenarios/crossing.yaml"
    ),
    horizons: Annotated[
        str, typer.Option(help="Horizons T, comma-separated ('' to skip the grid).")
    ] = "5,10,20",
    samples: Annotated[str, typer.Option(help="Sample sizes N_s, comma-separated.")] = "10,20,30",
    vs_paper_stack: Annotated[
        bool, typer.Option("--vs-paper-stack", help="Also solve with do-mpc as the paper did.")
    ] = False,
    vs_ipopt: Annotated[
        bool, typer.Option("--vs-ipopt", help="Also solve with our IPOPT (NLP) path.")
    ] = False,
    fatrop: Annotated[bool, typer.Option("--fatrop", help="Also solve with FATROP.")] = False,
    neighbours: Annotated[
        str, typer.Option(help="Neighbour counts for the scaling run ('' to skip).")
    ] = "1,3,7,15",
    run: Annotated[
        list[Path] | None,
        typer.Option("--run", help="Also run this scenario once and time it (repeatable)."),
    ] = None,
    projections: Annotated[
        int,
        typer.Option(
            min=0,
            help="Also bench the exact check's projections on a corpus of this many cases "
            "(0: no); it is written beside --out as .npz.",
        ),
    ] = 0,
    projection_run: Annotated[
        list[Path] | None,
        typer.Option(help="Record the corpus's first cases from this scenario's run (repeatable)."),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="JSON file to write.")] = Path(
        "runs/bench.json"
    ),
) -> None:
    """Time the paper's Table II grid, neighbour scaling, whole runs and the exact check's
    projections; JSON to --out."""
    from riskmpc.bench import bench_grid, bench_neighbours, bench_projections, bench_scenario
    from riskmpc.record import versions

    try:
        config = load_scenario(scenario)
        grid_h = _ints(horizons, "--horizons") if horizons.strip() else []
        grid_s = _ints(samples, "--samples")
        recorded_from = [load_scenario(path) for path in projection_run or []]
        counts = _ints(neighbours, "--neighbours") if neighbours.strip() else []
        runs = [load_scenario(path) for path in run or []]
    except ScenarioError as exc:
        raise _fail(exc) from None
    paths = (
        (["paper-stack"] if vs_paper_stack else [])
        + (["ipopt"] if vs_ipopt else [])
        + (["fatrop"] if fatrop else [])
    )
    if vs_paper_stack and importlib.util.find_spec("do_mpc") is None:
        raise _fail(
            ImportError("--vs-paper-stack needs do-mpc: pip install 'riskmpc[paper-stack]'")
        ) from None
    result: dict[str, Any] = {"versions": versions()}
    if grid_h:
        console.print(
            f"Table II grid on {scenario} (closed loop, both agents), "
            f"also handed to: {', '.join(paths) or 'none'}"
        )
        grid = bench_grid(
            config,
            grid_h,
            grid_s,
            paths,
            on_cell=lambda c: console.print(
                f"  T={c['horizon']:>2} N_s={c['n_samples']:>2}: riskmpc median "
                f"{c['paths']['riskmpc']['median_ms']:.1f} ms, {c['exit_status']} "
                f"({c['wall_time_s']:.0f} s)"
            ),
        )
        _print_grid(grid, ["riskmpc", *paths])
        result["grid"] = grid
    if counts:
        scaling = bench_neighbours(config, counts, nlp=vs_ipopt)
        table = Table(title="Solve time per agent vs neighbours (T, N_s of the scenario)")
        for column in ("neighbours", "path", "constrained", "median", "p95", "max", "certified"):
            table.add_column(column)
        for row in scaling["rows"]:
            table.add_row(
                str(row["neighbours"]),
                row["path"],
                f"{row['mean_constrained']:.1f}",
                f"{row['median_ms']:.1f}",
                f"{row['p95_ms']:.1f}",
                f"{row['max_ms']:.1f}",
                f"{row['certified_share']:.0%}",
            )
        console.print(table)
        result["neighbour_scaling"] = scaling
    if runs:
        result["runs"] = [bench_scenario(sc) for sc in runs]
        for r in result["runs"]:
            st = r["solve_time"]
            console.print(
                f"{r['scenario']}: {r['exit_status']}, median {st['median_ms']:.1f} ms, "
                f"p95 {st['p95_ms']:.1f}, max {st['max_ms']:.1f}, {r['over_period']} of "
                f"{r['n_solves']} solves over the period, certified {r['certified_share']:.1%}"
            )
    if projections:
        corpus = out.with_name(f"{out.stem}_projections.npz")
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            found = bench_projections(projections, recorded_from, corpus_out=corpus)
        except ValueError as exc:
            raise _fail(exc) from None
        _print_projections(found)
        result["projections"] = found
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    console.print(f"wrote {out}  (CPU: {result['versions']['cpu']})")


def _print_projections(found: dict[str, Any]) -> None:
    table = Table(
        title=f"Exact check: {found['cases']} projections ({found['recorded']} recorded, "
        f"{found['generated']} generated; {found['outside']} outside K)"
    )
    for column in ("method", "failures", "unsound", "p50 µs", "p99 µs", "max µs", "short p99 m"):
        table.add_column(column)
    for name, m in found["methods"].items():
        table.add_row(
            name,
            str(m["failures"]),
            str(m["unsound"]),
            f"{m['p50_us']:.0f}",
            f"{m['p99_us']:.0f}",
            f"{m['max_us']:.0f}",
            f"{m['shortfall_p99_m']:.2g}",
        )
    console.print(table)


def _print_grid(grid: dict[str, Any], paths: list[str]) -> None:
    table = Table(title="Solve time per MPC step [ms]")
    for column in (
        "T",
        "N_s",
        "path",
        "median",
        "p95",
        "max",
        "accepted",
        "certified",
        "outcome",
        "x riskmpc",
        "paper",
    ):
        table.add_column(column)
    for cell in grid["cells"]:
        paper = cell.get("paper_table_ii_ms")
        for name in paths:
            st = cell["paths"][name]
            ratio = cell["speedup_vs"].get(name)
            ours = name == "riskmpc"
            table.add_row(
                str(cell["horizon"]),
                str(cell["n_samples"]),
                name if not ours else f"riskmpc ({cell['solver_path']})",
                f"{st['median_ms']:.1f}",
                f"{st['p95_ms']:.1f}",
                f"{st['max_ms']:.1f}",
                f"{st['success_share']:.0%}",
                f"{cell['certified_share']:.0%}" if ours else "",
                cell["exit_status"] if ours else "",
                "-" if ratio is None else f"{ratio:.2f}",
                f"{paper['mean']}±{paper['std']}" if paper and ours else "",
            )
    console.print(table)
    console.print(
        "x riskmpc: that path's median over riskmpc's on the same problems (> 1: riskmpc is "
        "faster). paper: Table II, IPOPT+MA27 via do-mpc on a Ryzen 5800H (mean ± std)."
    )


class ExperimentName(StrEnum):
    """The paper's experiments, as `riskmpc experiment NAME` names them."""

    PREDICTION_ERRORS = "prediction-errors"
    ALPHA_THETA = "alpha-theta"
    FORMATION6 = "formation6"
    NOISE = "noise"
    TIMING = "timing"
    SCALING = "scaling"
    CALIBRATION = "calibration"
    REALTIME = "realtime"
    BASELINES = "baselines"


def _experiment_command(
    name: str,
    quick: bool,
    out: Path,
    backend: SweepBackend,
    address: str | None,
    workers: int | None,
    scenarios: Path | None,
    seeds: int | None = None,
    set_: list[str] | None = None,
    sigmas: str | None = None,
    sizes: str | None = None,
    pillars: str | None = None,
    grid: dict[str, str | None] | None = None,
) -> str:
    """The canonical command line that reproduces an experiment (recorded in experiment.json)."""
    args = ["riskmpc", "experiment", name, *(["--quick"] if quick else []), "--out", str(out)]
    if backend is not SweepBackend.LOCAL:
        args += ["--backend", backend.value]
    if address is not None:
        args += ["--address", address]
    if workers is not None:
        args += ["--workers", str(workers)]
    if scenarios is not None:
        args += ["--scenarios", str(scenarios)]
    if seeds is not None:
        args += ["--seeds", str(seeds)]
    if sigmas is not None:
        args += ["--sigmas", sigmas]
    if sizes is not None:
        args += ["--sizes", sizes]
    if pillars is not None:
        args += ["--pillars", pillars]
    for flag, value in (grid or {}).items():
        if value is not None:
            args += [f"--{flag}", value]
    for item in set_ or []:
        args += ["--set", item]
    return shlex.join(args)


@app.command()
def experiment(
    name: Annotated[
        ExperimentName,
        typer.Argument(
            help="One of the paper's experiments, or scaling (swarms), calibration (does "
            "alpha mean what it says), realtime (formation6 over Zenoh on the real clock, "
            "repeated) or baselines (against chance-constrained MPC and ORCA), which are not "
            "the paper's."
        ),
    ],
    quick: Annotated[
        bool, typer.Option("--quick", help="Small version (double integrator, 2 seeds).")
    ] = False,
    out: Annotated[Path, typer.Option("--out", help="Parent folder; writes OUT/NAME/.")] = Path(
        "runs/experiments"
    ),
    backend: _BackendOption = SweepBackend.LOCAL,
    address: _AddressOption = None,
    workers: _WorkersOption = None,
    scenarios: Annotated[
        Path | None,
        typer.Option(help="Folder with crossing.yaml and formation6.yaml; default ./scenarios."),
    ] = None,
    progress: Annotated[bool, typer.Option(help="Show progress bars.")] = True,
    seeds: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Seeds per point for alpha-theta and noise (default 50, --quick 2), "
            "scaling (default 5, --quick 1), calibration and baselines (default 20, --quick 1), "
            "runs per "
            "rtf for realtime (default 10, --quick 2); a smaller count is a prefix of the "
            "full sweep.",
        ),
    ] = None,
    sizes: Annotated[
        str | None,
        typer.Option(
            help="scaling and baselines: circle sizes N, e.g. 8,16,32 (default 2..64, "
            "baselines 8,16,32)."
        ),
    ] = None,
    pillars: Annotated[
        str | None,
        typer.Option(
            help="scaling and baselines: pillar counts of the 16-robot forests, e.g. 40 "
            "(default 20,40,60, baselines 40; none for no forest)."
        ),
    ] = None,
    sigmas: Annotated[
        str | None,
        typer.Option(
            help="noise and baselines: the noise stds [m], e.g. 0,0.1,0.3 (default 0..0.3)."
        ),
    ] = None,
    alphas: Annotated[
        str | None,
        typer.Option(help="calibration only: the alphas, e.g. 0.1,0.3 (default 0.05..0.5)."),
    ] = None,
    thetas: Annotated[
        str | None,
        typer.Option(help="calibration only: the thetas [m], e.g. 0,0.01 (default 0..0.1)."),
    ] = None,
    noises: Annotated[
        str | None,
        typer.Option(
            help="calibration only: error distributions from none, gaussian, student_t, "
            "biased (default all)."
        ),
    ] = None,
    chain: Annotated[
        int | None,
        typer.Option(
            min=0,
            help="calibration only: runs of the calibrated radius carried over, each against "
            "fixed theta (default 5, --quick 2; 0: none).",
        ),
    ] = None,
    rtfs: Annotated[
        str | None,
        typer.Option(help="realtime only: the real-time factors, e.g. 1,0.5 (default 1,0.5)."),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Setting for every run, section.field=value (repeatable), e.g. "
            "sim.backend=mujoco; not for timing.",
        ),
    ] = None,
) -> None:
    """Run one of the paper's experiments; writes figures, tables and experiment.json.

    Re-running a sweep experiment (alpha-theta, noise) into the same folder resumes it.
    """
    from riskmpc.experiments import LocalBackend, RayBackend
    from riskmpc.experiments.baselines import baselines
    from riskmpc.experiments.paper import EXPERIMENTS
    from riskmpc.experiments.realtime import realtime
    from riskmpc.experiments.risk_calibration import calibration
    from riskmpc.experiments.scaling import scaling

    command = _experiment_command(
        name.value,
        quick,
        out,
        backend,
        address,
        workers,
        scenarios,
        seeds,
        set_,
        sigmas,
        sizes,
        pillars,
        {
            "alphas": alphas,
            "thetas": thetas,
            "noises": noises,
            "chain": None if chain is None else str(chain),
            "rtfs": rtfs,
        },
    )
    sweeps = (
        ExperimentName.ALPHA_THETA,
        ExperimentName.NOISE,
        ExperimentName.SCALING,
        ExperimentName.CALIBRATION,
        ExperimentName.REALTIME,
        ExperimentName.BASELINES,
    )
    try:
        if seeds is not None and name not in sweeps:
            raise ValueError(
                "--seeds: only for the sweeps, alpha-theta, noise, scaling, calibration, "
                "baselines and realtime"
            )
        swarms = (ExperimentName.SCALING, ExperimentName.BASELINES)
        if (sizes is not None or pillars is not None) and name not in swarms:
            raise ValueError("--sizes, --pillars: only for scaling and baselines")
        if sigmas is not None and name not in (ExperimentName.NOISE, ExperimentName.BASELINES):
            raise ValueError("--sigmas: only for noise and baselines")
        calibrating = name is ExperimentName.CALIBRATION
        if not calibrating and any(v is not None for v in (alphas, thetas, noises, chain)):
            raise ValueError("--alphas, --thetas, --noises, --chain: only for calibration")
        if rtfs is not None and name is not ExperimentName.REALTIME:
            raise ValueError("--rtfs: only for realtime")
        if name is ExperimentName.REALTIME and (workers or 1) > 1:
            raise ValueError("--workers: realtime runs one run at a time (each uses every core)")
        if set_ and name is ExperimentName.TIMING:
            raise ValueError("--set: not for timing (use riskmpc bench)")
        extra: dict[str, Any] = {}
        if seeds is not None:
            extra["seeds"] = seeds
        if sigmas is not None:
            extra["sigmas"] = _floats(sigmas, "--sigmas")
        if sizes is not None:
            extra["sizes"] = _ints(sizes, "--sizes")
        if pillars is not None:
            extra["pillars"] = (
                [] if pillars.strip() == "none" else _ints(pillars, "--pillars", minimum=0)
            )
        if alphas is not None:
            extra["alphas"] = _floats(alphas, "--alphas")
        if thetas is not None:
            extra["thetas"] = _floats(thetas, "--thetas")
        if noises is not None:
            extra["noises"] = [n.strip() for n in noises.split(",") if n.strip()]
        if chain is not None:
            extra["chain"] = chain
        if rtfs is not None:
            extra["factors"] = _floats(rtfs, "--rtfs")
        if set_:
            extra["settings"] = _parse_set(set_)
        if backend is SweepBackend.LOCAL and address is not None:
            raise ValueError("--address: only with --backend ray")
        if backend is SweepBackend.RAY and workers is not None:
            raise ValueError("--workers: only with --backend local (Ray uses the cluster's CPUs)")
        runner = LocalBackend(workers) if backend is SweepBackend.LOCAL else RayBackend(address)
        others = {
            "scaling": scaling,
            "calibration": calibration,
            "realtime": realtime,
            "baselines": baselines,
        }
        meta = {**EXPERIMENTS, **others}[name.value](
            out,
            quick,
            runner,
            scenarios_dir=scenarios,
            command=command,
            progress=progress,
            **extra,
        )
    except (ValueError, ImportError, FileNotFoundError) as exc:
        raise _fail(exc) from None
    folder = Path(meta["out_dir"])
    console.print(f"{meta['title']}: {meta['wall_time_s']:.1f} s wall time")
    for key, value in meta["results"].items():
        if not isinstance(value, list | dict):
            console.print(f"  {key}: {value}")
    for files in meta["figures"].values():
        console.print(f"figure: {folder / files[0]}")
    for file in meta["tables"].values():
        console.print(f"table: {folder / file}")
    console.print(f"wrote {folder / 'experiment.json'}")


@app.command()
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
        raise _fail(ImportError(hint)) from None
    except (FileNotFoundError, FileExistsError, ValueError) as exc:
        raise _fail(exc) from None
    total = sum(written.messages.values())
    plans = (
        "no plans (the run has neither flight.mcap nor audit records)"
        if written.plans_from == "none"
        else f"plans from {written.plans_from}"
    )
    console.print(
        f"wrote {written.path}/: {total} messages on {len(written.messages)} topics, {plans}"
    )


@app.command()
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
        raise _fail(exc) from None
    console.print(f"wrote {written['html']} and {written['markdown']}")


if __name__ == "__main__":
    app()
