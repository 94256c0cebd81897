"""Child processes that do not outlive the process that started them (Linux).

A launcher killed with SIGKILL cannot stop its children: without this, a sweep's pool workers
and a Zenoh run's world and agents would go on computing as orphans. The kernel's parent-death
signal (prctl PR_SET_PDEATHSIG) sends them SIGTERM instead.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

__all__ = ["die_with_parent"]

_PR_SET_PDEATHSIG = 1  # prctl(2)


def die_with_parent(parent: int) -> None:
    """Have the kernel SIGTERM this process when `parent` (its launcher's pid) dies.

    Exits at once if the parent died before the signal was set. Elsewhere than Linux, or if
    prctl fails, it does nothing (the process then only outlives a launcher that was killed).
    """
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return
    if os.getppid() != parent:  # the launcher died before the signal was set
        os._exit(1)
