"""Parameter sweeps: grids of overrides times seeds, run locally or on Ray, stored as Parquet."""

from riskmpc.experiments.pools import LocalPool, RayPool
from riskmpc.experiments.store import read_results
from riskmpc.experiments.sweep import (
    METRIC_COLUMNS,
    Pool,
    RunSpec,
    execute,
    expand_grid,
    run_sweep,
)

__all__ = [
    "METRIC_COLUMNS",
    "Pool",
    "LocalPool",
    "RayPool",
    "RunSpec",
    "execute",
    "expand_grid",
    "read_results",
    "run_sweep",
]
