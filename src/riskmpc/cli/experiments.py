"""`riskmpc sweep` and `riskmpc experiment`: many runs in parallel, and the paper's
experiments (and ours) with their figures and tables."""

from __future__ import annotations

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
    AlphasOption,
    ChainOption,
    ExperimentArgument,
    ExperimentOutOption,
    ExperimentSetOption,
    NoisesOption,
    PillarsOption,
    QuickOption,
    RtfsOption,
    ScenariosOption,
    SeedsOption,
    SigmasOption,
    SizesOption,
    ThetasOption,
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
    name: ExperimentArgument,
    quick: QuickOption = False,
    out: ExperimentOutOption = Path("runs/experiments"),
    pool: PoolOption = SweepPool.LOCAL,
    address: AddressOption = None,
    workers: WorkersOption = None,
    scenarios: ScenariosOption = None,
    progress: Annotated[bool, typer.Option(help="Show progress bars.")] = True,
    seeds: SeedsOption = None,
    sizes: SizesOption = None,
    pillars: PillarsOption = None,
    sigmas: SigmasOption = None,
    alphas: AlphasOption = None,
    thetas: ThetasOption = None,
    noises: NoisesOption = None,
    chain: ChainOption = None,
    rtfs: RtfsOption = None,
    set_: ExperimentSetOption = None,
) -> None:
    """Run one of the paper's experiments; writes figures, tables and experiment.json.

    Re-running a sweep experiment (alpha-theta, noise) into the same folder resumes it.
    """
    from riskmpc.experiments.registry import run_experiment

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
        meta = run_experiment(
            name.value,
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
