"""Every experiment `riskmpc experiment NAME` runs, by name: the paper's and ours."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["experiment_names", "run_experiment"]


def _experiments() -> dict[str, Callable[..., dict[str, Any]]]:
    # Imported on demand: each experiment module pulls in its own (heavy) dependencies.
    from riskmpc.experiments.baselines import baselines
    from riskmpc.experiments.paper import EXPERIMENTS
    from riskmpc.experiments.realtime import realtime
    from riskmpc.experiments.risk_calibration import calibration
    from riskmpc.experiments.scaling import scaling

    ours: dict[str, Callable[..., dict[str, Any]]] = {
        "scaling": scaling,
        "calibration": calibration,
        "realtime": realtime,
        "baselines": baselines,
    }
    return {**EXPERIMENTS, **ours}


def experiment_names() -> tuple[str, ...]:
    """The names, the paper's experiments first, in the paper's order."""
    return tuple(_experiments())


def run_experiment(name: str, out: Path, quick: bool, pool: Any, **options: Any) -> dict[str, Any]:
    """Run experiment `name` into `out`/NAME/ on `pool`; its experiment.json's contents.

    Raises:
        ValueError: No experiment has that name (the message lists them).
    """
    experiments = _experiments()
    if name not in experiments:
        raise ValueError(f"experiment: '{name}' is none of {', '.join(experiments)}")
    return experiments[name](out, quick, pool, **options)
