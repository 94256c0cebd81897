"""`riskmpc` command line: a thin layer that loads, overrides, dispatches and prints.

Each module holds one family of commands; this one lists them, in the order `--help` shows.
"""

from __future__ import annotations

import typer

from riskmpc.cli import bench, experiments, records, run, scenario, zenoh
from riskmpc.cli.experiment_options import ExperimentName

__all__ = ["ExperimentName", "app"]

app = typer.Typer(
    add_completion=False,
    # Plain help: rich markup would eat the units in brackets ([m]) and label flags <bool>.
    rich_markup_mode=None,
    no_args_is_help=True,
    help="Data-driven distributionally robust CVaR MPC for multi-robot navigation.",
)
app.command()(run.run)
app.command()(zenoh.agent)
app.command("ros1-bridge")(zenoh.ros1_bridge)
app.command()(zenoh.certs)
app.command()(records.recover)
app.command()(records.replay)
app.command()(records.calibrate)
app.command()(records.plot)
app.command()(records.render)
app.command()(records.export)
app.command()(records.report)
app.command()(records.schema)
app.command()(experiments.sweep)
app.command()(experiments.experiment)
app.command()(bench.bench)
app.add_typer(scenario.app, name="scenario")
