"""Prediction error statistics versus horizon step (paper Fig. 4).

The paper's point: the q-step errors w^(q) = z_j(k|k) - z_j(k|k-q) grow with q and need not
be zero-mean, so a robust constraint must not assume a centred, fixed-size error.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from riskmpc.types import FloatArray

__all__ = ["prediction_error_figure"]

_FLAT_Z_TOLERANCE_M = 1e-6  # a z error below a micrometre everywhere is a planar run


def _nan_mean_std(values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean and population std over axis 0 ignoring NaN; NaN where no value exists.

    Written out rather than np.nanmean/np.nanstd so empty columns give NaN without warnings.
    """
    finite = np.isfinite(values)
    count = finite.sum(axis=0)
    filled = np.where(finite, values, 0.0)
    has = count > 0
    mean = np.divide(filled.sum(axis=0), count, out=np.full(count.shape, np.nan), where=has)
    squares = np.where(finite, (values - np.where(has, mean, 0.0)) ** 2, 0.0)
    var = np.divide(squares.sum(axis=0), count, out=np.full(count.shape, np.nan), where=has)
    return mean, np.sqrt(var)


def _plot_band(ax: Axes, steps: FloatArray, values: FloatArray, label: str, colour: str) -> None:
    mean, std = _nan_mean_std(values)
    ax.plot(steps, mean, color=colour, marker=".", label=label)
    ax.fill_between(steps, mean - std, mean + std, color=colour, alpha=0.2, linewidth=0)


def prediction_error_figure(errors: FloatArray, dt: float, title: str = "") -> Figure:
    """Mean +- std of the q-step prediction errors versus horizon step l = 1..T.

    Left axes: components x, y (and z unless it is ~0 everywhere); right axes: the Euclidean
    norm. Lines are the nan-aware mean over records (labels "x", "y", "z", "norm"), bands
    the population std (ddof = 0). A top axis shows the look-ahead time l * dt.

    Args:
        errors: Errors per record, shape (n_records, T, 3), metres, NaN where missing
            (e.g. `ErrorBank.last_errors` stacked over steps).
        dt: Sampling time in seconds, > 0.
        title: Figure title.

    Returns:
        The figure (two axes).

    Raises:
        ValueError: On a wrong shape, bad dt, or when no finite error exists at all.
    """
    values = np.asarray(errors, dtype=np.float64)
    if values.ndim != 3 or values.shape[1] < 1 or values.shape[2] != 3:
        raise ValueError(
            f"errors must have shape (n_records, T, 3) with T >= 1, got {values.shape}"
        )
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be a finite sampling time > 0 (seconds), got {dt!r}")
    if not np.any(np.isfinite(values)):
        raise ValueError("errors must contain at least one finite error; all are NaN or empty")

    steps = np.arange(1, values.shape[1] + 1, dtype=np.float64)
    z = values[..., 2]
    show_z = bool(np.any(np.abs(z[np.isfinite(z)]) > _FLAT_Z_TOLERANCE_M))
    components = ("x", "y", "z") if show_z else ("x", "y")

    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    ax_comp, ax_norm = fig.subplots(1, 2, sharex=True)
    for axis, (name, colour) in enumerate(zip(components, ("C0", "C1", "C2"), strict=False)):
        _plot_band(ax_comp, steps, values[..., axis], name, colour)
    _plot_band(ax_norm, steps, np.linalg.norm(values, axis=2), "norm", "C3")

    ax_comp.axhline(0.0, color="black", linewidth=0.6)
    ax_comp.set_ylabel("error component [m]")
    ax_norm.set_ylabel("error norm ‖w‖ [m]")
    for ax in (ax_comp, ax_norm):
        ax.set_xlabel("horizon step l")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, alpha=0.4)
        ax.legend(fontsize=8, loc="upper left")
        top = ax.secondary_xaxis("top", functions=(lambda step: step * dt, lambda s: s / dt))
        top.set_xlabel("look-ahead [s]")
    n_records = int(np.any(np.isfinite(values), axis=(1, 2)).sum())
    fig.suptitle(f"{title} ({n_records} records)" if title else f"{n_records} records")
    return fig
