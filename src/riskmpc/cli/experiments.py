"""`riskmpc sweep` and `riskmpc experiment`: many runs in parallel, and the paper's
experiments (and ours) with their figures and tables."""

from __future__ import annotations

import shlex
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from riskmpc.cli.common import (
    AddressOption,
    BackendOption,
    SweepBackend,
    WorkersOption,
    console,
    fail,
    floats,
    ints,
    parse_grid,
    parse_set,
)
from riskmpc.cli.printers import print_sweep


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
    backend: BackendOption = SweepBackend.LOCAL,
    address: AddressOption = None,
    workers: WorkersOption = None,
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
        axes = parse_grid(grid or [])
        specs = expand_grid(scenario, axes, seeds, parse_set(set_ or []))
        runner = LocalBackend(workers) if backend is SweepBackend.LOCAL else RayBackend(address)
        frame = run_sweep(specs, out / "results.parquet", runner, progress=progress)
    except (ValueError, ImportError) as exc:  # ScenarioError is a ValueError
        raise fail(exc) from None
    print_sweep(scenario.stem, frame, list(axes))
    console.print(f"wrote {out / 'results.parquet'} ({len(frame)} runs)")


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
    backend: BackendOption = SweepBackend.LOCAL,
    address: AddressOption = None,
    workers: WorkersOption = None,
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
            extra["sigmas"] = floats(sigmas, "--sigmas")
        if sizes is not None:
            extra["sizes"] = ints(sizes, "--sizes")
        if pillars is not None:
            extra["pillars"] = (
                [] if pillars.strip() == "none" else ints(pillars, "--pillars", minimum=0)
            )
        if alphas is not None:
            extra["alphas"] = floats(alphas, "--alphas")
        if thetas is not None:
            extra["thetas"] = floats(thetas, "--thetas")
        if noises is not None:
            extra["noises"] = [n.strip() for n in noises.split(",") if n.strip()]
        if chain is not None:
            extra["chain"] = chain
        if rtfs is not None:
            extra["factors"] = floats(rtfs, "--rtfs")
        if set_:
            extra["settings"] = parse_set(set_)
        if backend is SweepBackend.LOCAL and address is not None:
            raise ValueError("--address: only with --backend ray")
        if backend is SweepBackend.RAY and workers is not None:
            raise ValueError("--workers: only with --backend local (Ray uses the cluster's CPUs)")
        runner = LocalBackend(workers) if backend is SweepBackend.LOCAL else RayBackend(address)
        others: dict[str, Callable[..., dict[str, Any]]] = {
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
        raise fail(exc) from None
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
