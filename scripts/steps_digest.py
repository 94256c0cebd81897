"""Digests of run directories' steps.parquet without their wall-clock columns, to show that a
change left the runs bit for bit the same: `python scripts/steps_digest.py RUN_DIR...` prints
JSON (run -> rows, digest of the table, digest of the audit arrays but their timings).

A restructuring is proven by equal digests of runs before and after it with a large time
budget (`--set mpc.time_budget_s=10`), where no wall clock decides anything. `--drop NAME`
(repeatable) also leaves out a column and audit array of that name (one whose meaning the change
itself redefined, such as `iterations`; a name a run does not have is skipped).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

# What a wall clock measured: different on every run, and nothing else depends on it.
WALL_CLOCK_COLUMNS = ("solve_time_s", "qp_time_max_s")


def table_digest(run_dir: Path, drop: tuple[str, ...] = ()) -> tuple[int, str]:
    """(rows, sha256 of the steps table with the wall-clock columns and `drop` left out)."""
    table = pd.read_parquet(run_dir / "steps.parquet").drop(columns=list(WALL_CLOCK_COLUMNS))
    table = table.drop(columns=[c for c in drop if c in table.columns])
    rows = pd.util.hash_pandas_object(table, index=True).to_numpy()
    header = json.dumps([list(table.columns), [str(t) for t in table.dtypes]]).encode()
    return len(table), hashlib.sha256(header + rows.tobytes()).hexdigest()


def audit_digest(run_dir: Path, drop: tuple[str, ...] = ()) -> str:
    """sha256 over every agent's audit arrays, in name order, leaving out the timing arrays
    and `drop`."""
    digest = hashlib.sha256()
    for path in sorted(run_dir.glob("audit_*.npz")):
        with np.load(path) as audit:
            for name in sorted(n for n in audit.files if "time" not in n and n not in drop):
                array = audit[name]
                digest.update(f"{path.name}:{name}:{array.dtype}:{array.shape}".encode())
                digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def main() -> int:
    """The command line (see the module docstring); the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", type=Path)
    parser.add_argument("--drop", action="append", default=[], help="Also leave out NAME.")
    args = parser.parse_args()
    drop = tuple(args.drop)
    out = {}
    for run_dir in args.run_dirs:
        rows, table = table_digest(run_dir, drop)
        out[run_dir.name] = {
            "rows": rows,
            "steps_sha256": table,
            "audit_sha256": audit_digest(run_dir, drop),
        }
    json.dump(out, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
