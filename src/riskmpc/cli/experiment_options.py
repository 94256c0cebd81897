"""The options of `riskmpc experiment` and `riskmpc sweep` beyond the CLI's types: which
experiment takes which option, the pool that runs them, and the command line that reproduces
an experiment."""

from __future__ import annotations

import shlex
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import Any

from riskmpc.cli.common import SweepPool, floats, ints, parse_set

__all__ = ["ExperimentName", "checked_arguments", "experiment_command", "pool_of"]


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


_E = ExperimentName
_SWEEPS = (_E.ALPHA_THETA, _E.NOISE, _E.SCALING, _E.CALIBRATION, _E.REALTIME, _E.BASELINES)


def _pillars(text: str, flag: str) -> list[int]:
    return [] if text.strip() == "none" else ints(text, flag, minimum=0)


def _names(text: str, flag: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def _same(value: Any, flag: str) -> Any:
    return value


# The experiment-specific options: which experiments take each, the keyword it becomes, and how
# its text is read.
_OPTIONS: dict[str, tuple[tuple[ExperimentName, ...], str, Callable[[Any, str], Any]]] = {
    "seeds": (_SWEEPS, "seeds", _same),
    "sizes": ((_E.SCALING, _E.BASELINES), "sizes", ints),
    "pillars": ((_E.SCALING, _E.BASELINES), "pillars", _pillars),
    "sigmas": ((_E.NOISE, _E.BASELINES), "sigmas", floats),
    "alphas": ((_E.CALIBRATION,), "alphas", floats),
    "thetas": ((_E.CALIBRATION,), "thetas", floats),
    "noises": ((_E.CALIBRATION,), "noises", _names),
    "chain": ((_E.CALIBRATION,), "chain", _same),
    "rtfs": ((_E.REALTIME,), "factors", floats),
}


def _experiment_arguments(name: ExperimentName, given: dict[str, Any]) -> dict[str, Any]:
    """The experiment's keyword arguments from its options (None: not given), each checked."""
    extra = {}
    for flag, value in given.items():
        if value is None:
            continue
        takers, keyword, read = _OPTIONS[flag]
        if name not in takers:
            which = " and ".join(t.value for t in takers)
            if len(takers) > 2:
                which = f"the sweeps ({', '.join(t.value for t in takers)})"
            raise ValueError(f"--{flag}: only for {which}")
        extra[keyword] = read(value, f"--{flag}")
    return extra


def experiment_command(
    name: str,
    quick: bool,
    out: Path,
    pool: SweepPool,
    address: str | None,
    workers: int | None,
    scenarios: Path | None,
    given: dict[str, Any],
    set_: list[str],
) -> str:
    """The canonical command line that reproduces an experiment (recorded in experiment.json)."""
    args = ["riskmpc", "experiment", name, *(["--quick"] if quick else []), "--out", str(out)]
    if pool is not SweepPool.LOCAL:
        args += ["--pool", pool.value]
    for flag, value in {"address": address, "workers": workers, "scenarios": scenarios}.items():
        if value is not None:
            args += [f"--{flag}", str(value)]
    for flag, value in given.items():
        if value is not None:
            args += [f"--{flag}", str(value)]
    for item in set_:
        args += ["--set", item]
    return shlex.join(args)


def pool_of(pool: SweepPool, address: str | None, workers: int | None) -> Any:
    """The pool `--pool`, `--address` and `--workers` ask for (ValueError names a misfit)."""
    from riskmpc.experiments import LocalPool, RayPool

    if pool is SweepPool.LOCAL and address is not None:
        raise ValueError("--address: only with --pool ray")
    if pool is SweepPool.RAY and workers is not None:
        raise ValueError("--workers: only with --pool local (Ray uses the cluster's CPUs)")
    return LocalPool(workers) if pool is SweepPool.LOCAL else RayPool(address)


def checked_arguments(
    name: ExperimentName,
    given: dict[str, Any],
    pool: SweepPool,
    address: str | None,
    workers: int | None,
    set_: list[str],
) -> tuple[dict[str, Any], Any]:
    """The experiment's keyword arguments and the pool that runs it, every option checked
    against the experiment and the pool (ValueError names the option)."""
    extra = _experiment_arguments(name, given)
    if name is ExperimentName.REALTIME and (workers or 1) > 1:
        raise ValueError("--workers: realtime runs one run at a time (each uses every core)")
    if set_ and name is ExperimentName.TIMING:
        raise ValueError("--set: not for timing (use riskmpc bench)")
    if set_:
        extra["settings"] = parse_set(set_)
    return extra, pool_of(pool, address, workers)
