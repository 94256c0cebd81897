"""`riskmpc bench`: solve-time grid of paper Table II, side by side with the paper's own stack.

Every cell runs the two-agent crossing in closed loop (both agents solving) on the scenario's
solver path (the halfspace path by default), then hands the very same problems (each period's
state and forecasts, in order) to the other solver paths, so all ratios come from one run on one
machine. Each path's input is fingerprinted, so the JSON shows that they saw the same problems.
It is a benchmark: nothing here asserts a time.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riskmpc.config import ScenarioConfig, scenario_from_dict, solver_path
from riskmpc.constraints import NeighbourForecast
from riskmpc.control.protocol import Controller, ControlResult, PeriodProblem
from riskmpc.geometry import box
from riskmpc.records.metrics import solve_time_stats
from riskmpc.records.run_dir import versions
from riskmpc.runner import make_agent_controller, make_dynamics
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.types import SolverPath, SolveStatus

__all__ = [
    "PAPER_TABLE_II_MS",
    "bench_grid",
    "bench_neighbours",
    "bench_projections",
    "bench_scenario",
]

# Paper Table II (IPOPT + MA27 through do-mpc, Ryzen 5800H): mean and std per (T, N_s) [ms].
PAPER_TABLE_II_MS = {
    (5, 10): (19, 2), (5, 20): (40, 13), (5, 30): (63, 18),
    (10, 10): (27, 8), (10, 20): (60, 18), (10, 30): (102, 76),
    (20, 10): (41, 12), (20, 20): (113, 35), (20, 30): (184, 127),
}  # fmt: skip
RESOLVE_PATHS = ("paper-stack", "ipopt", "fatrop")


def _summary(results: Sequence[ControlResult], fingerprint: str) -> dict:
    """Statistics of a path's solves: times, iterations, accepted and certified shares."""
    times = np.array([r.solve_time_s for r in results])
    out: dict[str, Any] = solve_time_stats(times)
    out["n_solves"] = len(results)
    out["median_iterations"] = float(np.median([r.iterations for r in results]))
    out["median_qps"] = float(np.median([r.qps for r in results]))
    out["success_share"] = float(np.mean([r.status is SolveStatus.OK for r in results]))
    out["problems_sha256"] = fingerprint
    return out


def _with(scenario: ScenarioConfig, overrides: dict[str, Any]) -> ScenarioConfig:
    return scenario_from_dict(scenario.model_dump(mode="json"), overrides)


def _problems(steps) -> list[tuple[np.ndarray, list[NeighbourForecast]]]:
    """Each recorded period's state and forecasts, in the agent's neighbour order."""
    return [(s.result.states[0], list(s.forecasts.values())) for s in steps]


def _fingerprint(problems, goal: np.ndarray, theta: float, alpha: float, d_min: float) -> str:
    """SHA-256 of everything a path is handed, in order (same digest = same problems)."""
    digest = hashlib.sha256(np.asarray([theta, alpha, d_min, *goal], float).tobytes())
    for x0, forecasts in problems:
        digest.update(np.ascontiguousarray(x0, float).tobytes())
        for f in forecasts:
            for array in (f.centers, f.A, f.b, f.samples, f.weights):
                digest.update(np.ascontiguousarray(array, float).tobytes())
    return digest.hexdigest()


def _resolver(path: SolverPath, scenario: ScenarioConfig, agent) -> Controller:
    """The controller of `path` for the recorded agent's problems (every neighbour in slots)."""
    dynamics = agent.controller.dynamics
    if path is SolverPath.PAPER_STACK:
        from riskmpc.bench.paper_stack import PaperStackController

        return PaperStackController(
            dynamics,
            scenario.mpc,
            scenario.solver,
            n_neighbours=len(agent.neighbour_ids),
            n_samples=scenario.risk.n_samples,
        )
    nlp = _with(scenario, {"solver.nlp_solver": path.value, "mpc.prune_neighbours": False})
    return make_agent_controller(nlp, dynamics)


def _resolve(path: str, scenario: ScenarioConfig, agent, problems) -> list[ControlResult]:
    """Hand the recorded problems to another path, warm-starting as that path does itself."""
    theta, alpha, d_min = scenario.risk.theta, scenario.risk.alpha, scenario.risk.d_min
    controller = _resolver(SolverPath(path), scenario, agent)
    return [
        controller.step(PeriodProblem(x0, agent.goal_state, f, theta, alpha, d_min))
        for x0, f in problems
    ]


def bench_grid(
    scenario: ScenarioConfig,
    horizons: Sequence[int] = (5, 10, 20),
    sample_sizes: Sequence[int] = (10, 20, 30),
    paths: Sequence[str] = (),
    on_cell: Callable[[dict], None] | None = None,
) -> dict:
    """Time every (T, N_s) cell on the scenario (the crossing) for each solver path.

    Args:
        scenario: The two-agent crossing.
        horizons, sample_sizes: The grid (paper Table II: {5, 10, 20} x {10, 20, 30}).
        paths: Paths to hand the first agent's recorded problems to, from `RESOLVE_PATHS`:
            "paper-stack" (do-mpc, as the paper built it), "ipopt" and "fatrop" (our NLP).
        on_cell: Called with each finished cell (progress output).

    Returns:
        JSON-ready dict: per cell the closed-loop outcome (exit status, collision, closest
        approach, certified and fallback shares) and per path its statistics, with ratios.
    """
    unknown = set(paths) - set(RESOLVE_PATHS)
    if unknown:
        raise ValueError(f"paths: unknown {sorted(unknown)} (allowed: {list(RESOLVE_PATHS)})")
    cells = []
    for T in horizons:
        for ns in sample_sizes:
            sc = _with(scenario, {"mpc.horizon": T, "risk.n_samples": ns})
            start = time.perf_counter()
            result = run_scenario(sc)
            rollout = result.rollout
            all_steps = [s for per in rollout.steps.values() for s in per]
            first = next(iter(result.agents))
            agent = result.agents[first]
            problems = _problems(rollout.steps[first])
            risk = sc.risk
            fingerprint = _fingerprint(
                problems, agent.goal_state, risk.theta, risk.alpha, risk.d_min
            )
            ours = _summary([s.result for s in all_steps], fingerprint)
            ours["first_agent_median_ms"] = solve_time_stats(
                np.array([s.result.solve_time_s for s in rollout.steps[first]])
            )["median_ms"]
            statuses = [s.result.status for s in all_steps]
            cell: dict[str, Any] = {
                "horizon": T,
                "n_samples": ns,
                "solver_path": solver_path(sc),
                "exit_status": rollout.exit_status.value,
                "collision": rollout.collided,
                "min_point_to_shape_m": rollout.min_pairwise_distance(),
                "certified_share": float(np.mean([s.result.certified for s in all_steps])),
                "status_counts": {k.value: statuses.count(k) for k in set(statuses)},
                "over_period_share": float(
                    np.mean([s.result.solve_time_s > sc.mpc.dt for s in all_steps])
                ),
                "paths": {"riskmpc": ours},
            }
            for name in paths:
                resolved = _resolve(name, sc, agent, problems)
                cell["paths"][name] = _summary(resolved, fingerprint)
            # The re-solved paths saw the first agent's problems: compare with its own times.
            cell["speedup_vs"] = {
                name: cell["paths"][name]["median_ms"] / ours["first_agent_median_ms"]
                for name in paths
            }
            if (T, ns) in PAPER_TABLE_II_MS:
                mean, std = PAPER_TABLE_II_MS[(T, ns)]
                cell["paper_table_ii_ms"] = {"mean": mean, "std": std}
            cell["wall_time_s"] = time.perf_counter() - start
            cells.append(cell)
            if on_cell is not None:
                on_cell(cell)
    return {"benchmark": "table_ii_grid", "cells": cells, "versions": versions()}


def bench_scenario(scenario: ScenarioConfig) -> dict:
    """One closed-loop run: solve-time statistics over every agent, outcome, certified share."""
    start = time.perf_counter()
    result = run_scenario(scenario)
    rollout = result.rollout
    steps = [s for per in rollout.steps.values() for s in per]
    times = np.array([s.result.solve_time_s for s in steps])
    min_z = min(float(np.min(np.asarray(x)[:, 2])) for x in rollout.states.values())
    return {
        "benchmark": "scenario",
        "scenario": scenario.name,
        "solver_path": solver_path(scenario),
        "agents": len(rollout.steps),
        "exit_status": rollout.exit_status.value,
        "collision": rollout.collided,
        "min_point_to_shape_m": rollout.min_pairwise_distance(),
        "min_altitude_m": min_z,
        "solve_time": solve_time_stats(times),
        "n_solves": len(steps),
        "over_period": int(np.sum(times > scenario.mpc.dt)),
        "certified_share": float(np.mean([s.result.certified for s in steps])),
        "status_counts": {
            k: [s.result.status.value for s in steps].count(k)
            for k in {s.result.status.value for s in steps}
        },
        "wall_time_s": time.perf_counter() - start,
        "versions": versions(),
    }


def bench_projections(
    count: int,
    scenarios: Sequence[ScenarioConfig] = (),
    seed: int = 0,
    corpus_out: str | Path | None = None,
) -> dict:
    """The exact check's projections onto K = O ⊕ S_alpha: failures and time per method.

    The corpus is every projection the controller asks for in one run of each of `scenarios`
    (up to `count`), topped up to `count` with `riskmpc.geometry.corpus.stress_cases(seed)`; every
    method (DAQP as the controller uses it, Clarabel, the half-space bound alone) runs on it,
    and Clarabel's closest points check that each answer is a sound lower bound.

    Args:
        count: Cases in the corpus (>= 1).
        scenarios: The runs to record from; none: generated cases only.
        seed: Seed of the generated cases.
        corpus_out: Write the corpus there (.npz, `riskmpc.geometry.corpus.save_corpus`).
    """
    from riskmpc.geometry.corpus import METHODS, evaluate, recording, save_corpus, stress_cases

    if count < 1:
        raise ValueError(f"--projections: must be >= 1, got {count}")
    start = time.perf_counter()
    recorded: list = []
    for scenario in scenarios:
        with recording() as cases:
            run_scenario(scenario)
        recorded.extend(cases)
    cases = recorded[:count] + stress_cases(max(0, count - len(recorded)), seed)
    if corpus_out is not None:
        save_corpus(corpus_out, cases)
    result = evaluate(cases, list(METHODS))
    return {
        "benchmark": "projections",
        "recorded_from": [scenario.name for scenario in scenarios],
        "recorded": min(len(recorded), count),
        "generated": len(cases) - min(len(recorded), count),
        **result,
        "wall_time_s": time.perf_counter() - start,
        "versions": versions(),
    }


def bench_neighbours(
    scenario: ScenarioConfig,
    counts: Sequence[int] = (1, 3, 7, 15),
    solves: int = 20,
    seed: int = 0,
    nlp: bool = False,
    on_count: Callable[[dict], None] | None = None,
) -> dict:
    """Solve time of one agent against n neighbours (synthetic), on the scenario's path.

    The agent flies along +x; the neighbours stand in pairs on both sides of its path, 3 m off
    its axis (2 m clear of their boxes) and 4 m apart along it, with random error samples.
    Each count runs `solves` periods as the agent advances along its own plan. With `nlp`, the
    IPOPT path is timed too, without and with pruning.
    """
    dyn = make_dynamics(scenario.model)
    T, ns = scenario.mpc.horizon, scenario.risk.n_samples
    start = dyn.hover_state(np.array([0.0, 0.0, 1.0]))
    goal = dyn.hover_state(np.array([12.0, 0.0, 1.0]))
    variants: list[tuple[str, dict[str, Any]]] = [("halfspace", {"solver.nlp_solver": "halfspace"})]
    if nlp:
        variants += [
            ("ipopt", {"solver.nlp_solver": "ipopt", "mpc.prune_neighbours": False}),
            ("ipopt-pruned", {"solver.nlp_solver": "ipopt", "mpc.prune_neighbours": True}),
        ]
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
        for name, overrides in variants:
            controller = make_agent_controller(_with(sc, overrides), dyn)
            x, results, risk = start, [], sc.risk
            for _ in range(solves):
                r = controller.step(
                    PeriodProblem(x, goal, forecasts, risk.theta, risk.alpha, risk.d_min)
                )
                results.append(r)
                x = r.states[1]
            active = [
                n if r.active_neighbours is None else len(r.active_neighbours) for r in results
            ]
            row = {
                "neighbours": n,
                "path": name,
                "mean_constrained": float(np.mean(active)),
                "certified_share": float(np.mean([r.certified for r in results])),
                **_summary(results, ""),
            }
            del row["problems_sha256"]
            rows.append(row)
            if on_count is not None:
                on_count(row)
    return {"benchmark": "neighbour_scaling", "rows": rows, "versions": versions()}


def _placeholder_agents(n: int) -> list[dict]:
    """n agents far apart (only the count matters to the controller)."""
    return [
        {"id": f"a{k}", "start": [100.0 * k, 0.0, 1.0], "goal": [100.0 * k, 5.0, 1.0]}
        for k in range(n)
    ]
