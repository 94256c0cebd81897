"""scripts/steps_digest.py: equal digests for runs that differ only in wall-clock timings."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("steps_digest", ROOT / "scripts" / "steps_digest.py")
assert _spec is not None and _spec.loader is not None
steps_digest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(steps_digest)


def _run(folder: Path, px: float = 1.0, solve_s: float = 0.003, solve_times=(0.003,)) -> Path:
    folder.mkdir()
    table = {"agent": ["a1", "a1"], "step": [0, 1], "px": [0.0, px], "solve_time_s": [solve_s] * 2}
    table["qp_time_max_s"] = [0.001, 0.002]
    pd.DataFrame(table).to_parquet(folder / "steps.parquet")
    np.savez(folder / "audit_a1.npz", params=np.arange(4.0), solve_time_s=np.array(solve_times))
    return folder


def test_only_wall_clock_columns_and_timing_arrays_leave_the_digests_unchanged(tmp_path):
    base = _run(tmp_path / "base")
    timing = _run(tmp_path / "timing", solve_s=0.9, solve_times=(0.7,))
    moved = _run(tmp_path / "moved", px=1.0 + 1e-15)
    assert steps_digest.table_digest(base) == steps_digest.table_digest(timing)
    assert steps_digest.audit_digest(base) == steps_digest.audit_digest(timing)
    assert steps_digest.table_digest(base)[1] != steps_digest.table_digest(moved)[1]
    np.savez(moved / "audit_a1.npz", params=np.arange(4.0) + 1e-15, solve_time_s=np.zeros(1))
    assert steps_digest.audit_digest(base) != steps_digest.audit_digest(moved)


def test_a_dropped_name_leaves_the_digests_unchanged_and_a_missing_one_is_skipped(tmp_path):
    base = _run(tmp_path / "base")
    counted = _run(tmp_path / "counted")
    table = pd.read_parquet(counted / "steps.parquet").assign(qps=[1, 2])
    table.to_parquet(counted / "steps.parquet")
    np.savez(counted / "audit_a1.npz", params=np.arange(4.0), qps=np.ones(2), solve_time_s=[0.0])
    assert steps_digest.table_digest(base) != steps_digest.table_digest(counted)
    assert steps_digest.audit_digest(base) != steps_digest.audit_digest(counted)
    drop = ("qps",)
    assert steps_digest.table_digest(base, drop) == steps_digest.table_digest(counted, drop)
    assert steps_digest.audit_digest(base, drop) == steps_digest.audit_digest(counted, drop)
