"""The results table of a sweep: one Parquet part file per finished run, plus a consolidated copy.

Layout for a results path `out/results.parquet`:

    out/results.parquet.parts/<run_id>.parquet   one row each, written as the run finishes
    out/results.parquet                          all rows, rewritten at the end of a sweep

Every file is written to a temporary name in its own folder, fsynced and renamed over the final
name, so a reader (or a process killed at any instant) sees each part either whole or not at all.
A part's name is its run id, so a run is present at most once and resuming needs only a directory
listing. The parts are the record; the consolidated file is a snapshot of them for readers, and
its rows also count as finished if the parts folder has since been removed. One sweep at a time
may write to a results path.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from riskmpc.atomic import atomic_write

__all__ = ["finished_ids", "parts_dir", "read_results", "write_consolidated", "write_row"]

_PART_SUFFIX = ".parquet"


def parts_dir(results_path: str | Path) -> Path:
    """The folder holding one part file per finished run: `<results_path>.parts`."""
    path = Path(results_path)
    return path.with_name(path.name + ".parts")


def write_row(results_path: str | Path, row: Mapping[str, Any]) -> Path:
    """Store one finished run as its own part file, atomically.

    Args:
        results_path: The sweep's results file (its parts folder is created if missing).
        row: A flat row with a string `run_id`; values must be Parquet-compatible scalars.

    Returns:
        The part file written.
    """
    run_id = row.get("run_id")
    if not isinstance(run_id, str) or not run_id or "/" in run_id or run_id.startswith("."):
        raise ValueError(f"row: run_id must be a non-empty file-name-safe string, got {run_id!r}")
    path = parts_dir(results_path) / f"{run_id}{_PART_SUFFIX}"
    atomic_write(path, lambda tmp: pq.write_table(pa.Table.from_pylist([dict(row)]), tmp))
    return path


def finished_ids(results_path: str | Path) -> set[str]:
    """Run ids already stored, from the part files' names and the consolidated file."""
    done = {p.name.removesuffix(_PART_SUFFIX) for p in _part_files(results_path)}
    path = Path(results_path)
    if path.is_file():
        done.update(pq.read_table(path, columns=["run_id"]).column("run_id").to_pylist())
    return done


def read_results(results_path: str | Path) -> pd.DataFrame:
    """All stored rows: every part, plus rows of the consolidated file that have no part.

    Rows are sorted by run id, so the same set of runs always reads back in the same order.

    Raises:
        FileNotFoundError: neither the results file nor its parts folder exists.
    """
    path, parts = Path(results_path), parts_dir(results_path)
    if not path.is_file() and not parts.is_dir():
        raise FileNotFoundError(f"results_path: no results at {path} (nor a folder {parts})")
    tables = [pq.read_table(p) for p in _part_files(results_path)]
    if path.is_file():
        have = pa.array([t.column("run_id")[0].as_py() for t in tables], pa.string())
        snapshot = pq.read_table(path)
        keep = pc.invert(pc.is_in(snapshot.column("run_id"), value_set=have))
        tables.append(snapshot.filter(keep))
    if not tables:
        return pd.DataFrame({"run_id": pd.Series([], dtype=object)})
    table = pa.concat_tables(tables, promote_options="permissive")
    return table.to_pandas().sort_values("run_id", kind="stable").reset_index(drop=True)


def write_consolidated(results_path: str | Path) -> pd.DataFrame:
    """Rewrite the consolidated results file from the parts, atomically; return the table."""
    frame = read_results(results_path)
    atomic_write(
        results_path,
        lambda tmp: pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), tmp),
    )
    return frame


def _part_files(results_path: str | Path) -> list[Path]:
    # Temporary files end in ".tmp", so an interrupted write is never read as a part.
    folder = parts_dir(results_path)
    return sorted(folder.glob(f"*{_PART_SUFFIX}")) if folder.is_dir() else []
