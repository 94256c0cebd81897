"""Where a sweep's runs execute: a local process pool, or a Ray cluster (the `ray` extra)."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

from riskmpc.experiments.sweep import RunSpec, execute
from riskmpc.lifetime import die_with_parent

__all__ = ["LocalPool", "RayPool"]


@dataclass(frozen=True)
class LocalPool:
    """A pool of worker processes on this machine.

    A worker that dies (killed, out of memory, a crash in native code) breaks the pool, and
    `BrokenProcessPool` propagates: the rows stored so far stay, and re-running resumes. A
    launcher that dies (SIGKILL, SIGTERM) takes its workers with it (on Linux, the kernel's
    parent-death signal): no orphan goes on computing runs nobody will store.

    Attributes:
        workers: Number of processes; None means one per core (`os.cpu_count()`).
    """

    workers: int | None = None

    def __post_init__(self) -> None:
        if self.workers is not None and (isinstance(self.workers, bool) or self.workers < 1):
            raise ValueError(f"workers: must be None or an integer >= 1, got {self.workers!r}")

    def map_unordered(self, specs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        """Run the specs in the pool; see `Pool`."""
        if not specs:
            return
        workers = min(self.workers or os.cpu_count() or 1, len(specs))
        # Spawned workers start clean: CasADi and BLAS state are not safe to fork.
        context = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=context,
            initializer=die_with_parent,
            initargs=(os.getpid(),),
        )
        try:
            for future in as_completed([pool.submit(execute, spec) for spec in specs]):
                yield future.result()
        finally:
            # Queued runs are dropped; runs in progress finish (their rows are then lost).
            pool.shutdown(wait=True, cancel_futures=True)


@dataclass(frozen=True)
class RayPool:
    """Ray tasks, one CPU each, on a local instance or an existing cluster.

    Each task reads its spec's scenario file, so on a cluster the file (and riskmpc itself) must
    be present at the same path on every node. An already initialised Ray session is reused.

    Attributes:
        address: Cluster address ("auto", "ray://host:10001", ...); None starts a local instance.
        num_cpus: CPUs of the local instance; None means all cores. Only with address None.
    """

    address: str | None = None
    num_cpus: int | None = None

    def __post_init__(self) -> None:
        if self.num_cpus is not None and (isinstance(self.num_cpus, bool) or self.num_cpus < 1):
            raise ValueError(f"num_cpus: must be None or an integer >= 1, got {self.num_cpus!r}")
        if self.num_cpus is not None and self.address is not None:
            raise ValueError("num_cpus: only for a local instance (address None), not a cluster")

    def map_unordered(self, specs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        """Run the specs as Ray tasks; see `Pool`."""
        if not specs:
            return
        ray = _import_ray()
        if not ray.is_initialized():
            # "local" always starts a fresh instance, never attaching to one found on the machine.
            ray.init(
                address=self.address or "local",
                num_cpus=self.num_cpus,
                include_dashboard=False,
                log_to_driver=False,
            )
        task = ray.remote(num_cpus=1)(execute)
        pending = [task.remote(spec) for spec in specs]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        finally:
            for ref in pending:
                ray.cancel(ref)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ImportError(
            "RayPool needs Ray: install riskmpc[ray] (pip install 'riskmpc[ray]')"
        ) from None
    return ray
