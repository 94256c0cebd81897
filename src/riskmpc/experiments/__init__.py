"""Parameter sweeps: grids of overrides times seeds, run locally or on Ray, stored as Parquet."""

from riskmpc.experiments.backends import Backend, LocalBackend, RayBackend
from riskmpc.experiments.store import read_results
from riskmpc.experiments.sweep import METRIC_COLUMNS, RunSpec, execute, expand_grid, run_sweep

__all__ = [
    "METRIC_COLUMNS",
    "Backend",
    "LocalBackend",
    "RayBackend",
    "RunSpec",
    "execute",
    "expand_grid",
    "read_results",
    "run_sweep",
]
