"""The options of `riskmpc experiment` and `riskmpc sweep`: their declarations, which
experiment takes which option, the pool that runs them, and the command line that reproduces
an experiment."""

from __future__ import annotations

import shlex
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from riskmpc.cli.common import SweepPool, floats, ints, parse_set

__all__ = [
    "ExperimentArgument",
    "ExperimentName",
    "checked_arguments",
    "experiment_command",
    "pool_of",
]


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


# The arguments and options of `riskmpc experiment`.
ExperimentArgument = Annotated[
    ExperimentName,
    typer.Argument(
        help="One of the paper's experiments, or scaling (swarms), calibration (does "
        "alpha mean what it says), realtime (formation6 over Zenoh on the real clock, "
        "repeated) or baselines (against chance-constrained MPC and ORCA), which are not "
        "the paper's."
    ),
]
QuickOption = Annotated[
    bool, typer.Option("--quick", help="Small version (double integrator, 2 seeds).")
]
ExperimentOutOption = Annotated[
    Path, typer.Option("--out", help="Parent folder; writes OUT/NAME/.")
]
ScenariosOption = Annotated[
    Path | None,
    typer.Option(help="Folder with crossing.yaml and formation6.yaml; default ./scenarios."),
]
SeedsOption = Annotated[
    int | None,
    typer.Option(
        min=1,
        help="Seeds per point for alpha-theta and noise (default 50, --quick 2), "
        "scaling (default 5, --quick 1), calibration and baselines (default 20, --quick 1), "
        "runs per "
        "rtf for realtime (default 10, --quick 2); a smaller count is a prefix of the "
        "full sweep.",
    ),
]
SizesOption = Annotated[
    str | None,
    typer.Option(
        help="scaling and baselines: circle sizes N, e.g. 8,16,32 (default 2..64, "
        "baselines 8,16,32)."
    ),
]
PillarsOption = Annotated[
    str | None,
    typer.Option(
        help="scaling and baselines: pillar counts of the 16-robot forests, e.g. 40 "
        "(default 20,40,60, baselines 40; none for no forest)."
    ),
]
SigmasOption = Annotated[
    str | None,
    typer.Option(help="noise and baselines: the noise stds [m], e.g. 0,0.1,0.3 (default 0..0.3)."),
]
AlphasOption = Annotated[
    str | None,
    typer.Option(help="calibration only: the alphas, e.g. 0.1,0.3 (default 0.05..0.5)."),
]
ThetasOption = Annotated[
    str | None,
    typer.Option(help="calibration only: the thetas [m], e.g. 0,0.01 (default 0..0.1)."),
]
NoisesOption = Annotated[
    str | None,
    typer.Option(
        help="calibration only: error distributions from none, gaussian, student_t, "
        "biased, shift (default all)."
    ),
]
ChainOption = Annotated[
    int | None,
    typer.Option(
        min=0,
        help="calibration only: runs of the calibrated radius carried over, each against "
        "fixed theta (default 5, --quick 2; 0: none).",
    ),
]
RtfsOption = Annotated[
    str | None,
    typer.Option(help="realtime only: the real-time factors, e.g. 1,0.5 (default 1,0.5)."),
]
ExperimentSetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        help="Setting for every run, section.field=value (repeatable), e.g. "
        "sim.plant=mujoco; not for timing.",
    ),
]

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
