"""`riskmpc scenario circle|forest`: write a swarm benchmark scenario as validated YAML."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from riskmpc.generators import circle_scenario, forest_scenario, scenario_yaml

app = typer.Typer(
    # Plain help: rich markup would eat the units in brackets ([m]) and label flags <bool>.
    rich_markup_mode=None,
    no_args_is_help=True,
    help="Write a swarm benchmark scenario (the antipodal circle, a pillar forest) as YAML.",
)
_console = Console()
_err = Console(stderr=True)

_Out = Annotated[Path | None, typer.Option("--out", help="YAML file to write; default: stdout.")]
_Agents = Annotated[int, typer.Option("--agents", min=2, max=64, help="Robots, 2..64.")]
_Seed = Annotated[int, typer.Option(min=0, help="Seed of the scenario.")]


def write_text(text: str, out: Path | None) -> None:
    """Write `text` to the file `out` (making its folder), or to stdout when `out` is None."""
    if out is None:
        typer.echo(text, nl=False)
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    _console.print(f"wrote {out}")


@app.command()
def circle(
    agents: _Agents = 16,
    radius: Annotated[
        float | None,
        typer.Option(min=1.0, help="Circle radius [m]; default max(8, agents x spacing / 2 pi)."),
    ] = None,
    spacing: Annotated[
        float, typer.Option(min=0.5, help="Arc between neighbouring starts [m] (sets the radius).")
    ] = 2.5,
    seed: _Seed = 0,
    out: _Out = None,
) -> None:
    """The antipodal circle: every robot flies to the opposite point (seeds > 0 jitter starts)."""
    try:
        data = circle_scenario(agents, radius=radius, spacing=spacing, seed=seed)
    except ValueError as exc:  # ScenarioError too
        _err.print(f"[bold red]error:[/] {exc}")
        raise typer.Exit(code=2) from None
    write_text(scenario_yaml(data), out)


@app.command()
def forest(
    agents: _Agents = 16,
    pillars: Annotated[int, typer.Option(min=0, max=60, help="Pillars, 0..60.")] = 40,
    seed: _Seed = 0,
    field: Annotated[
        float | None,
        typer.Option(min=4.0, help="Side of the square field [m]; default by density."),
    ] = None,
    goal_stagger: Annotated[
        float,
        typer.Option(
            min=0.0,
            max=20.0,
            help="Every second lane's goal this much farther out [m]; with 2 (16 robots, 40 "
            "pillars) neighbouring goals are 2.8 m apart instead of 1.94 m.",
        ),
    ] = 0.0,
    out: _Out = None,
) -> None:
    """Two orthogonal streams of robots through a random field of pillars."""
    try:
        data = forest_scenario(
            agents, pillars, seed=seed, field_m=field, goal_stagger_m=goal_stagger
        )
    except ValueError as exc:
        _err.print(f"[bold red]error:[/] {exc}")
        raise typer.Exit(code=2) from None
    write_text(scenario_yaml(data), out)
