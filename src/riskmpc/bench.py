"""`riskmpc bench`: solve-time grid of paper Table II, side by side with the paper's own stack.

Every cell runs the two-agent crossing in closed loop (both agents solving) with our controller,
then re-solves the very same problems with the other solver paths, so all ratios come from one
run on one machine. It is a benchmark: nothing here asserts a time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from riskmpc.config import ScenarioConfig, scenario_from_dict
from riskmpc.constraints import NeighbourForecast
from riskmpc.geometry import box
from riskmpc.record import versions
from riskmpc.runner import make_agent_controller, make_controller, make_dynamics, run_scenario
from riskmpc.sim.metrics import solve_time_stats
from riskmpc.types import SolveStatus

__all__ = ["PAPER_TABLE_II_MS", "bench_grid", "bench_neighbours"]

# Paper Table II (IPOPT + MA27 through do-mpc, Ryzen 5800H): mean and std per (T, N_s) [ms].
PAPER_TABLE_II_MS = {
    (5, 10): (19, 2), (5, 20): (40, 13), (5, 30): (63, 18),
    (10, 10): (27, 8), (10, 20): (60, 18), (10, 30): (102, 76),
    (20, 10): (41, 12), (20, 20): (113, 35), (20, 30): (184, 127),
}  # fmt: skip


def _summary(times_s: Sequence[float], iterations: Sequence[int], ok: Sequence[bool]) -> dict:
    out: dict[str, Any] = solve_time_stats(np.asarray(times_s))
    out["n_solves"] = len(times_s)
    out["median_iterations"] = float(np.median(iterations)) if iterations else float("nan")
    out["success_share"] = float(np.mean(ok)) if ok else float("nan")
    return out


def _with(scenario: ScenarioConfig, overrides: dict[str, Any]) -> ScenarioConfig:
    return scenario_from_dict(scenario.model_dump(mode="json"), overrides)


def _resolve_fatrop(scenario: ScenarioConfig, steps) -> dict:
    """Re-solve the recorded problems from the same start with FATROP (stage-structured IPM)."""
    fatrop = _with(scenario, {"solver.nlp_solver": "fatrop"})
    controller = make_controller(fatrop, make_dynamics(fatrop.model))
    times, iters, ok = [], [], []
    for s in steps:
        r = controller.solve(s.result.record.params, s.result.record.initial_guess)
        times.append(r.solve_time_s)
        iters.append(r.iterations)
        ok.append(r.status is SolveStatus.OK)
    return _summary(times, iters, ok)


def _resolve_paper_stack(scenario: ScenarioConfig, agent, steps) -> dict:
    """The same sequence of problems through do-mpc, with do-mpc's own warm start."""
    from riskmpc.paper_stack import PaperStackController

    dyn = agent.controller.dynamics
    ps = PaperStackController(
        dyn,
        scenario.mpc,
        scenario.solver,
        n_neighbours=len(agent.neighbour_ids),
        n_samples=scenario.risk.n_samples,
    )
    layout = agent.controller.controller_for(len(agent.neighbour_ids)).parameter_layout
    times, iters, ok = [], [], []
    for s in steps:
        x0 = layout.get(s.result.record.params, "x0")
        forecasts: list[NeighbourForecast] = [s.forecasts[j] for j in agent.neighbour_ids]
        r = ps.step(
            x0,
            agent.goal_state,
            forecasts,
            scenario.risk.theta,
            scenario.risk.alpha,
            scenario.risk.d_min,
        )
        times.append(r.solve_time_s)
        iters.append(r.iterations)
        ok.append(r.success)
    return _summary(times, iters, ok)


def bench_grid(
    scenario: ScenarioConfig,
    horizons: Sequence[int] = (5, 10, 20),
    sample_sizes: Sequence[int] = (10, 20, 30),
    paths: Sequence[str] = ("riskmpc",),
    on_cell: Callable[[dict], None] | None = None,
) -> dict:
    """Time every (T, N_s) cell on the scenario (the crossing) for each solver path.

    Args:
        scenario: The two-agent crossing (DR-CVaR mode).
        horizons, sample_sizes: The grid (paper Table II: {5, 10, 20} x {10, 20, 30}).
        paths: "riskmpc" (our IPOPT controller, closed loop), "fatrop" (same problems,
            FATROP), "paper-stack" (same problems through do-mpc, as the paper built them).
        on_cell: Called with each finished cell (progress output).

    Returns:
        JSON-ready dict: cells with per-path statistics and ratios, machine and versions.
    """
    cells = []
    for T in horizons:
        for ns in sample_sizes:
            # Table II times the full problem: every neighbour constrained at every step.
            sc = _with(
                scenario, {"mpc.horizon": T, "risk.n_samples": ns, "mpc.prune_neighbours": False}
            )
            start = time.perf_counter()
            result = run_scenario(sc)
            steps = {a: result.rollout.steps[a] for a in result.agents}
            all_steps = [s for per in steps.values() for s in per]
            cell: dict[str, Any] = {
                "horizon": T,
                "n_samples": ns,
                "exit_status": result.rollout.exit_status.value,
                "paths": {
                    "riskmpc": _summary(
                        [s.result.solve_time_s for s in all_steps],
                        [s.result.iterations for s in all_steps],
                        [s.result.status is SolveStatus.OK for s in all_steps],
                    )
                },
            }
            first = next(iter(result.agents))
            if "fatrop" in paths:
                cell["paths"]["fatrop"] = _resolve_fatrop(sc, steps[first])
            if "paper-stack" in paths:
                cell["paths"]["paper-stack"] = _resolve_paper_stack(
                    sc, result.agents[first], steps[first]
                )
            ours = cell["paths"]["riskmpc"]["median_ms"]
            cell["speedup_vs"] = {
                name: stats["median_ms"] / ours
                for name, stats in cell["paths"].items()
                if name != "riskmpc"
            }
            if (T, ns) in PAPER_TABLE_II_MS:
                mean, std = PAPER_TABLE_II_MS[(T, ns)]
                cell["paper_table_ii_ms"] = {"mean": mean, "std": std}
            cell["wall_time_s"] = time.perf_counter() - start
            cells.append(cell)
            if on_cell is not None:
                on_cell(cell)
    return {"benchmark": "table_ii_grid", "cells": cells, "versions": versions()}


def bench_neighbours(
    scenario: ScenarioConfig,
    counts: Sequence[int] = (1, 3, 7, 15),
    solves: int = 20,
    seed: int = 0,
    on_count: Callable[[dict], None] | None = None,
) -> dict:
    """Solve time of one agent against n neighbours, without and with pruning (synthetic).

    The agent flies along +x; the neighbours stand in pairs on both sides of its path, 3 m off
    its axis (2 m clear of their boxes) and 4 m apart along it, with random error samples.
    Each count runs `solves` warm-started solves as the agent advances along its own plan.
    """
    dyn = make_dynamics(scenario.model)
    T, ns = scenario.mpc.horizon, scenario.risk.n_samples
    start = dyn.hover_state(np.array([0.0, 0.0, 1.0]))
    goal = dyn.hover_state(np.array([12.0, 0.0, 1.0]))
    rows = []
    for n in counts:
        rng = np.random.default_rng(seed)
        sc = _with(scenario, {"agents": _placeholder_agents(n + 1)})
        shape = box(np.asarray(sc.agents[1].shape_size))
        forecasts = [
            NeighbourForecast(
                np.tile([1.5 + 4.0 * (k // 2), 3.0 if k % 2 == 0 else -3.0, 1.0], (T, 1)),
                shape.A,
                shape.b,
                rng.normal(0.0, 0.1, (T, ns, 3)),
                np.full((T, ns), 1.0 / ns),
            )
            for k in range(n)
        ]
        for pruning in (False, True):
            controller = make_agent_controller(_with(sc, {"mpc.prune_neighbours": pruning}), dyn)
            x, times, iters, ok, active, resolves = start, [], [], [], [], 0
            for _ in range(solves):
                r = controller.step(x, goal, forecasts, sc.risk.theta, sc.risk.alpha, sc.risk.d_min)
                times.append(r.solve_time_s)
                iters.append(r.iterations)
                ok.append(r.status is SolveStatus.OK)
                active.append(len(r.active_neighbours))  # PrunedController always names them
                resolves += r.pruning_resolves
                x = r.states[1]
            row = {
                "neighbours": n,
                "pruning": pruning,
                "mean_constrained": float(np.mean(active)),
                "pruning_resolves": resolves,
                **_summary(times, iters, ok),
            }
            rows.append(row)
            if on_count is not None:
                on_count(row)
    return {"benchmark": "neighbour_scaling", "rows": rows, "versions": versions()}


def _placeholder_agents(n: int) -> list[dict]:
    """n agents far apart (only the count matters to the controller's NLP)."""
    return [
        {"id": f"a{k}", "start": [100.0 * k, 0.0, 1.0], "goal": [100.0 * k, 5.0, 1.0]}
        for k in range(n)
    ]
