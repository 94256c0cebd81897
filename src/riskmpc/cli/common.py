"""What the commands share: the consoles, the parsing of --set, --grid and lists, errors."""

from __future__ import annotations

import math
import re
import sys
from enum import StrEnum
from typing import Annotated, Any

import typer
import yaml
from rich.console import Console
from rich.markup import escape

from riskmpc.config import ScenarioError

# Tables stay readable in logs and CI, where rich would otherwise assume 80 columns.
console = Console(width=None if sys.stdout.isatty() else 140)
err_console = Console(stderr=True)
_EXPONENT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def number(value: Any) -> Any:
    """YAML 1.1 reads 1e-3 as a string; settings and sweeps need it as a number."""
    return float(value) if isinstance(value, str) and _EXPONENT.fullmatch(value) else value


def parse_set(items: list[str]) -> dict[str, Any]:
    """`--set section.field=value` items as overrides (values parsed as YAML)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ScenarioError("--set", [f"'{item}' is not of the form section.field=value"])
        key, raw = item.split("=", 1)
        out[key.strip()] = number(yaml.safe_load(raw))
    return out


def fail(exc: Exception) -> typer.Exit:
    """Print `exc` as one error line and give the exit (code 2) to raise."""
    # Escaped: messages hold brackets ("riskmpc[mujoco]", "world.obstacles[0]") rich would eat.
    err_console.print(f"[bold red]error:[/] {escape(str(exc))}")
    return typer.Exit(code=2)


class SweepPool(StrEnum):
    """Where `riskmpc sweep` runs."""

    LOCAL = "local"
    RAY = "ray"


# Options shared by `sweep` and `experiment`.
PoolOption = Annotated[SweepPool, typer.Option("--pool", help="Where the runs execute.")]
AddressOption = Annotated[
    str | None, typer.Option(help="Ray cluster address; default: a new local instance.")
]
WorkersOption = Annotated[
    int | None, typer.Option(min=1, help="Local worker processes; default: one per core.")
]


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """`--grid section.field=v1,v2,...` items as sweep axes (values parsed as YAML)."""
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
        out[key] = [number(v) for v in values]
    return out


def ints(text: str, name: str, minimum: int = 1) -> list[int]:
    """A comma-separated option `name` as integers >= `minimum` (ValueError names it)."""
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError(name, [f"'{text}' is not a comma-separated list of integers"]) from None
    if not values or min(values) < minimum:
        raise ScenarioError(name, [f"'{text}': every value must be an integer >= {minimum}"])
    return values


def floats(text: str, name: str) -> list[float]:
    """A comma-separated option `name` as numbers (ValueError names it)."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError(name, [f"'{text}' is not a comma-separated list of numbers"]) from None
    if not values or not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise ScenarioError(name, [f"'{text}': every value must be a finite number >= 0"])
    return values
