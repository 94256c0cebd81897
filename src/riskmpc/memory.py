"""How much memory a run will need, estimated before it starts, and the check against the machine.

A lockstep run keeps every agent's every period until it ends: the period's problem (its packed
data, for replay), the reference and the plan, and the forecasts of the near neighbours with their
error samples; the audit record then copies the same into arrays. What dominates is, per
agent-period, the near neighbours' samples and weights (T x N_s x 4 floats each) and the reciprocal
plans of all paired neighbours (T x 3 each), so the estimate grows as agents x periods x
(min(N - 1, solver.max_neighbours) x T x N_s + (N - 1) x T).
"""

from __future__ import annotations

import os

from riskmpc.config import ScenarioConfig, ScenarioError

__all__ = ["available_bytes", "check_fits", "estimate_run_bytes"]

_FLOAT = 8  # bytes
# Fitted to the peak RSS of two lockstep runs with audit records on the 2-core VM (circles of 8
# and 16 robots, 8.2 s and 10.2 s simulated: 348 and 700 MiB, estimated 361 and 751 MiB): what
# a process holds before its first period (Python, NumPy, CasADi, the plant) [bytes], and the
# peak bytes per byte counted below (the audit copy is made one agent at a time).
_BASE_BYTES = 260 * 2**20
_MEASURED_SHARE = 0.6


def estimate_run_bytes(scenario: ScenarioConfig, audit: bool = True, processes: int = 1) -> int:
    """The peak memory of a run of `scenario` that lasts until sim.t_final [bytes], an estimate
    (within about 10 % on the circles it was fitted to): in one process (lockstep), or spread
    over `processes` (the Zenoh runtime: one per agent and the world)."""
    agents = len(scenario.agents)
    others = agents - 1 + len(scenario.world.obstacles)
    T, n_s = scenario.mpc.horizon, scenario.risk.n_samples
    n_x, n_u = (12, 4) if scenario.model.kind == "quadrotor" else (6, 3)
    near = min(others, scenario.solver.max_neighbours)
    far = others - near
    paired = agents - 1  # every robot: its shared plan, or its position when decentralized
    periods = int(scenario.sim.t_final / scenario.mpc.dt) + 1
    forecast = T * 3 + 24 + T * n_s * 4 + T * 3  # centres, A and b, samples, weights, plan
    problem = 2 * n_x + T * 3 + near * forecast + paired * (T * 3 + 4) + far * (T * 5 + 1)
    policy = T * n_u + (T + 1) * n_x + T * n_u * n_x
    kept = near * (forecast + T * 3)  # the forecasts the step keeps, with their errors
    per_period = problem + 2 * policy + kept
    copies = 2 if audit else 1  # the audit record's arrays copy the steps
    floats = agents * periods * per_period * copies
    return int(processes * _BASE_BYTES + _MEASURED_SHARE * _FLOAT * floats)


def available_bytes() -> int:
    """Memory this process may still take [bytes]: the kernel's MemAvailable, else all of it."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_fits(scenario: ScenarioConfig, audit: bool = True, processes: int = 1) -> int:
    """The estimate, or ScenarioError when it exceeds the memory available now."""
    need, have = estimate_run_bytes(scenario, audit, processes), available_bytes()
    if need > have:
        hint = "--no-audit, " if audit else ""
        raise ScenarioError(
            "memory",
            [
                f"the run needs about {need / 2**30:.1f} GiB and {have / 2**30:.1f} GiB are "
                f"available: use {hint}fewer agents, a shorter sim.t_final or fewer "
                "risk.n_samples"
            ],
        )
    return need
