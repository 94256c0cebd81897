"""`riskmpc sweep` and `riskmpc experiment`: many runs in parallel, and the paper's
experiments (and ours) with their figures and tables."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from riskmpc.cli.common import (
    AddressOption,
    PoolOption,
    SweepPool,
    WorkersOption,
    console,
    fail,
    parse_grid,
    parse_set,
)
from riskmpc.cli.experiment_options import (
    ExperimentName,
    checked_arguments,
    experiment_command,
    pool_of,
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
    pool: PoolOption = SweepPool.LOCAL,
    address: AddressOption = None,
    workers: WorkersOption = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Setting for every run, section.field=value (repeatable)."),
    ] = None,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
) -> None:
    """Run every grid point with every seed in parallel; re-running resumes an interrupted sweep."""
    from riskmpc.experiments import expand_grid, run_sweep

    try:
        runner = pool_of(pool, address, workers)
        axes = parse_grid(grid or [])
        specs = expand_grid(scenario, axes, seeds, parse_set(set_ or []))
        frame = run_sweep(specs, out / "results.parquet", runner, progress=progress)
    except (ValueError, ImportError) as exc:  # ScenarioError is a ValueError
        raise fail(exc) from None
    print_sweep(scenario.stem, frame, list(axes))
    console.print(f"wrote {out / 'results.parquet'} ({len(frame)} runs)")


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
    pool: PoolOption = SweepPool.LOCAL,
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
            "biased, shift (default all)."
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
    from riskmpc.experiments.baselines import baselines
    from riskmpc.experiments.paper import EXPERIMENTS
    from riskmpc.experiments.realtime import realtime
    from riskmpc.experiments.risk_calibration import calibration
    from riskmpc.experiments.scaling import scaling

    given = {
        "seeds": seeds,
        "sizes": sizes,
        "pillars": pillars,
        "sigmas": sigmas,
        "alphas": alphas,
        "thetas": thetas,
        "noises": noises,
        "chain": chain,
        "rtfs": rtfs,
    }
    command = experiment_command(
        name.value, quick, out, pool, address, workers, scenarios, given, set_ or []
    )
    try:
        extra, runner = checked_arguments(name, given, pool, address, workers, set_ or [])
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
    _print_experiment(meta)


def _print_experiment(meta: dict[str, Any]) -> None:
    """What an experiment wrote: its scalar results, figures and tables."""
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
