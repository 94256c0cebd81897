"""`riskmpc bench`: the paper's Table II grid, neighbour scaling, whole runs and the exact
check's projections, timed; JSON out."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Annotated, Any

import typer

from riskmpc.cli.common import console, fail, ints
from riskmpc.cli.printers import print_grid, print_projections, print_scaling
from riskmpc.config import ScenarioError, load_scenario

BenchScenarioOption = Annotated[Path, typer.Option("--scenario", help="Two-agent scenario.")]
HorizonsOption = Annotated[
    str, typer.Option(help="Horizons T, comma-separated ('' to skip the grid).")
]
SampleSizesOption = Annotated[str, typer.Option(help="Sample sizes N_s, comma-separated.")]
VsPaperStackOption = Annotated[
    bool, typer.Option("--vs-paper-stack", help="Also solve with do-mpc as the paper did.")
]
VsIpoptOption = Annotated[
    bool, typer.Option("--vs-ipopt", help="Also solve with our IPOPT (NLP) path.")
]
FatropOption = Annotated[bool, typer.Option("--fatrop", help="Also solve with FATROP.")]
NeighboursOption = Annotated[
    str, typer.Option(help="Neighbour counts for the scaling run ('' to skip).")
]
RunsOption = Annotated[
    list[Path] | None,
    typer.Option("--run", help="Also run this scenario once and time it (repeatable)."),
]
ProjectionsOption = Annotated[
    int,
    typer.Option(
        min=0,
        help="Also bench the exact check's projections on a corpus of this many cases "
        "(0: no); it is written beside --out as .npz.",
    ),
]
ProjectionRunOption = Annotated[
    list[Path] | None,
    typer.Option(help="Record the corpus's first cases from this scenario's run (repeatable)."),
]
BenchOutOption = Annotated[Path, typer.Option("--out", help="JSON file to write.")]


def bench(
    scenario: BenchScenarioOption = Path("scenarios/crossing.yaml"),
    horizons: HorizonsOption = "5,10,20",
    samples: SampleSizesOption = "10,20,30",
    vs_paper_stack: VsPaperStackOption = False,
    vs_ipopt: VsIpoptOption = False,
    fatrop: FatropOption = False,
    neighbours: NeighboursOption = "1,3,7,15",
    run: RunsOption = None,
    projections: ProjectionsOption = 0,
    projection_run: ProjectionRunOption = None,
    out: BenchOutOption = Path("runs/bench.json"),
) -> None:
    """Time the paper's Table II grid, neighbour scaling, whole runs and the exact check's
    projections; JSON to --out."""
    from riskmpc.records.run_dir import versions

    try:
        config = load_scenario(scenario)
        grid_h = ints(horizons, "--horizons") if horizons.strip() else []
        grid_s = ints(samples, "--samples")
        recorded_from = [load_scenario(path) for path in projection_run or []]
        counts = ints(neighbours, "--neighbours") if neighbours.strip() else []
        runs = [load_scenario(path) for path in run or []]
    except ScenarioError as exc:
        raise fail(exc) from None
    paths = (
        (["paper-stack"] if vs_paper_stack else [])
        + (["ipopt"] if vs_ipopt else [])
        + (["fatrop"] if fatrop else [])
    )
    if vs_paper_stack and importlib.util.find_spec("do_mpc") is None:
        raise fail(
            ImportError("--vs-paper-stack needs do-mpc: pip install 'riskmpc[paper-stack]'")
        ) from None
    result: dict[str, Any] = {}
    if grid_h:
        result["grid"] = _grid(config, scenario, grid_h, grid_s, paths)
    if counts:
        from riskmpc.bench.benchmarks import bench_neighbours

        result["neighbour_scaling"] = bench_neighbours(config, counts, nlp=vs_ipopt)
        print_scaling(result["neighbour_scaling"])
    if runs:
        result["runs"] = _runs(runs)
    if projections:
        result["projections"] = _projections(projections, recorded_from, out)
    # After the runs: how they ran (compiled model functions or not) is known by then.
    result = {"versions": versions(), **result}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    console.print(f"wrote {out}  (CPU: {result['versions']['cpu']})")


def _grid(config, scenario: Path, horizons: list[int], samples: list[int], paths: list[str]):
    """The Table II grid, printed cell by cell and as a table."""
    from riskmpc.bench.benchmarks import bench_grid

    console.print(
        f"Table II grid on {scenario} (closed loop, both agents), "
        f"also handed to: {', '.join(paths) or 'none'}"
    )
    grid = bench_grid(
        config,
        horizons,
        samples,
        paths,
        on_cell=lambda c: console.print(
            f"  T={c['horizon']:>2} N_s={c['n_samples']:>2}: riskmpc median "
            f"{c['paths']['riskmpc']['median_ms']:.1f} ms, {c['exit_status']} "
            f"({c['wall_time_s']:.0f} s)"
        ),
    )
    print_grid(grid, ["riskmpc", *paths])
    return grid


def _runs(runs) -> list[dict[str, Any]]:
    """Each scenario run once and timed, one line each."""
    from riskmpc.bench.benchmarks import bench_scenario

    timed = [bench_scenario(sc) for sc in runs]
    for r in timed:
        st = r["solve_time"]
        console.print(
            f"{r['scenario']}: {r['exit_status']}, median {st['median_ms']:.1f} ms, "
            f"p95 {st['p95_ms']:.1f}, max {st['max_ms']:.1f}, {r['over_period']} of "
            f"{r['n_solves']} solves over the period, certified {r['certified_share']:.1%}"
        )
    return timed


def _projections(cases: int, recorded_from, out: Path) -> dict[str, Any]:
    """The exact check's projections on a corpus of `cases`, written beside `out` as .npz."""
    from riskmpc.bench.benchmarks import bench_projections

    corpus = out.with_name(f"{out.stem}_projections.npz")
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        found = bench_projections(cases, recorded_from, corpus_out=corpus)
    except ValueError as exc:
        raise fail(exc) from None
    print_projections(found)
    return found
