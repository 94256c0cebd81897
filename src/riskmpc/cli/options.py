"""The options of `riskmpc run` and those several commands share, declared once: a command's
signature then reads as a list of names."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from riskmpc.types import Mode, Setting


class RuntimeKind(StrEnum):
    """Who carries observations and commands in `riskmpc run`."""

    LOCKSTEP = "lockstep"
    ZENOH = "zenoh"


ScenarioArgument = Annotated[Path, typer.Argument(help="Scenario YAML file.")]
SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="Any setting as section.field=value (repeatable)."),
]
ProgressOption = Annotated[bool, typer.Option(help="Show a progress bar.")]

# `riskmpc run`: the flags that set one setting each (None: the scenario's).
RunOutOption = Annotated[Path, typer.Option("--out", help="Run directory to write.")]
ModeOption = Annotated[Mode | None, typer.Option(help="Collision constraint.")]
SettingOption = Annotated[Setting | None, typer.Option(help="Prediction setting.")]
AlphaOption = Annotated[float | None, typer.Option(help="CVaR level alpha in (0, 1).")]
ThetaOption = Annotated[float | None, typer.Option(help="Wasserstein radius theta >= 0 [m].")]
SamplesOption = Annotated[int | None, typer.Option(help="Error samples N_s >= 1.")]
HorizonOption = Annotated[int | None, typer.Option(help="Horizon T >= 1 [steps].")]
NoiseOption = Annotated[
    float | None, typer.Option(help="Std of perception and prediction noise [m].")
]
SeedOption = Annotated[int | None, typer.Option(help="Seed of every random stream.")]
RuntimeOption = Annotated[
    RuntimeKind, typer.Option(help="lockstep (in-process) or zenoh (a process per agent).")
]
FaultOption = Annotated[
    list[str] | None,
    typer.Option(
        "--fault",
        help="zenoh only, repeatable: drop:0.3, delay:80ms, kill:a2@3.0, restart:a2@4.0.",
    ),
]
RemoteOption = Annotated[
    list[str] | None,
    typer.Option(
        "--remote",
        help="zenoh only, repeatable: an agent started elsewhere with `riskmpc agent`.",
    ),
]
AuditOption = Annotated[
    bool,
    typer.Option(
        help="Write the audit record (audit_<agent>.npz, for replay and the prediction "
        "error figure); about 25 MB per robot-minute at 64 robots."
    ),
]
Ros2Option = Annotated[
    bool,
    typer.Option(
        "--ros2",
        help="zenoh only: also publish as ROS 2 topics over rmw_zenoh (runtime.ros2).",
    ),
]
# Security of a zenoh run (`run`, `agent`): runtime.tls_dir and runtime.insecure.
TlsDirOption = Annotated[
    Path | None,
    typer.Option(
        "--tls-dir",
        help="zenoh: a folder of `riskmpc certs`; mutual TLS and an access-control list "
        "between every process (runtime.tls_dir).",
    ),
]
InsecureOption = Annotated[
    bool,
    typer.Option(
        "--insecure",
        help="zenoh: allow listening off loopback without TLS (runtime.insecure).",
    ),
]
