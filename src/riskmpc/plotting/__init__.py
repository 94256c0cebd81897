"""Figures from saved results; the only subpackage that imports matplotlib.

Every function builds a `matplotlib.figure.Figure` directly (never pyplot's global state),
so figures render headless and in worker processes.
"""

from __future__ import annotations

from riskmpc.plotting.errors import prediction_error_figure
from riskmpc.plotting.runs import plot_run
from riskmpc.plotting.saving import save_figure
from riskmpc.plotting.trajectories import formation_figure_3d, trajectory_figure

__all__ = [
    "formation_figure_3d",
    "plot_run",
    "prediction_error_figure",
    "save_figure",
    "trajectory_figure",
]
