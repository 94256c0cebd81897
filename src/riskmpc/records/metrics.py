"""Run metrics: closest approaches, collisions, time to goal, path length, solve statistics."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from riskmpc.runtime.result import Rollout

__all__ = ["deadlock_times", "solve_time_stats", "summarize"]

# Deadlock: an agent away from its goal that has come less than _DEADLOCK_PROGRESS_M closer to
# it over the last _DEADLOCK_WINDOW_S (a mean approach slower than 0.1 m/s).
_DEADLOCK_WINDOW_S = 3.0
_DEADLOCK_PROGRESS_M = 0.3


def solve_time_stats(times_s: np.ndarray) -> dict[str, float]:
    """Median, p95, p99, mean, std and max of solve times, in milliseconds."""
    ms = 1e3 * np.asarray(times_s, dtype=float)
    keys = ("median_ms", "p95_ms", "p99_ms", "mean_ms", "std_ms", "max_ms")
    if ms.size == 0:
        return {k: float("nan") for k in keys}
    return {
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "p99_ms": float(np.percentile(ms, 99)),
        "mean_ms": float(ms.mean()),
        "std_ms": float(ms.std()),
        "max_ms": float(ms.max()),
    }


def deadlock_times(
    times: np.ndarray, positions: np.ndarray, goal: np.ndarray, tolerance: float
) -> np.ndarray:
    """The control instants [s] at which an agent is deadlocked.

    Deadlocked at t: farther than `tolerance` from its goal, and less than 0.3 m closer to it
    than 3 s before (so not before 3 s into the run).

    Args:
        times: Control instants [s], (K,).
        positions: The agent's positions at them [m], (K, 3).
        goal: Its goal [m], (3,).
        tolerance: Goal tolerance [m].
    """
    times = np.asarray(times, float)
    distance = np.linalg.norm(np.asarray(positions, float) - goal, axis=1)
    earlier = np.searchsorted(times, times - _DEADLOCK_WINDOW_S + 1e-9)
    started = times >= times[0] + _DEADLOCK_WINDOW_S - 1e-9
    stuck = distance[earlier] - distance < _DEADLOCK_PROGRESS_M
    return times[started & stuck & (distance > tolerance)]


def _period(rollout: Rollout) -> float:
    """The control period [s] (inf for a run of one instant)."""
    return rollout.times[1] - rollout.times[0] if len(rollout.times) > 1 else np.inf


def _mean_theta(agents: dict[str, dict[str, Any]]) -> list[float] | None:
    thetas = [v["calibrated_theta"] for v in agents.values() if v["calibrated_theta"]]
    return np.mean(thetas, axis=0).tolist() if thetas else None


def summarize(rollout: Rollout) -> dict[str, Any]:
    """The metrics of a run as plain JSON-ready data."""
    pairs = {
        f"{a}-{b}": {
            "min_center_distance_m": m.center_distance,
            "min_point_to_shape_m": m.point_to_shape,
            "collision_time_s": m.collision_time,
        }
        for (a, b), m in rollout.pairs.items()
    }
    agents = {}
    budget = rollout.time_budget_s
    tilts = rollout.plant_report.get("max_tilt_rad", {})
    for a, steps in rollout.steps.items():
        statuses = [s.result.status for s in steps]
        states = np.asarray(rollout.states[a])
        solve = np.array([s.result.solve_time_s for s in steps])
        qp = np.array([s.result.qp_time_max_s for s in steps])
        failures: Counter = Counter()
        for s in steps:
            failures.update(s.result.failures)
        goal = rollout.goals.get(a)
        stuck = (
            deadlock_times(
                np.asarray(rollout.times[: len(states)]),
                states[:, :3],
                goal,
                rollout.goal_tolerance,
            )
            if goal is not None and rollout.goal_tolerance is not None and len(states) > 1
            else np.zeros(0)
        )
        straight = float(np.linalg.norm(goal - states[0, :3])) if goal is not None else np.nan
        agents[a] = {
            "time_to_goal_s": rollout.goal_times.get(a),
            "min_altitude_m": float(np.min(states[:, 2])),
            "path_length_m": rollout.path_length.get(a),
            "path_ratio": rollout.path_length.get(a, np.nan) / straight if straight > 0 else None,
            "steps": len(steps),
            "fallbacks": sum(s.is_fallback for s in statuses),
            "fallbacks_by_kind": {
                kind.value: sum(s is kind for s in statuses)
                for kind in set(statuses)
                if kind.is_fallback
            },
            "solver_statuses": {
                text: sum(s.result.solver_status == text for s in steps)
                for text in sorted({s.result.solver_status for s in steps})
            },
            "failures": {k: int(v) for k, v in sorted(failures.items()) if v},
            "solve_time": solve_time_stats(solve),
            "budget_overrun_max_ms": _overrun_ms(solve, budget),
            "qp_time_max_ms": 1e3 * float(np.max(qp, initial=0.0)),
            "over_budget_plus_qp": _beyond_one_qp(solve, qp, budget),
            "mean_constrained_neighbours": float(np.mean([s.constrained_neighbours for s in steps]))
            if steps
            else 0.0,
            "pruning_resolves": sum(s.result.pruning_resolves for s in steps),
            "certified": sum(s.result.certified for s in steps),
            "time_budget_cuts": sum(
                s.result.budget_cut or "(time budget)" in s.result.solver_status for s in steps
            ),
            "median_iterations": float(np.median([s.result.iterations for s in steps]))
            if steps
            else 0,
            "median_qps": float(np.median([s.result.qps for s in steps])) if steps else 0,
            "deadlock_s": float(len(stuck) * _period(rollout)) if len(stuck) else 0.0,
            "deadlock_first_s": float(stuck[0]) if len(stuck) else None,
            "max_tilt_rad": tilts.get(a),
            # The calibrated radius theta_l of its last period (risk.calibration: adaptive).
            "calibrated_theta": np.asarray(steps[-1].theta, float).tolist()
            if steps and np.ndim(steps[-1].theta)
            else None,
        }
    all_times = np.concatenate(
        [[s.result.solve_time_s for s in steps] for steps in rollout.steps.values()]
    )
    arrivals = [v["time_to_goal_s"] for v in agents.values()]
    failures = Counter()
    for v in agents.values():
        failures.update(v["failures"])
    return {
        "exit_status": rollout.exit_status.value,
        "error": rollout.error,
        "collision": rollout.collided,
        "duration_s": rollout.times[-1],
        "time_to_all_goals_s": max(arrivals) if arrivals and None not in arrivals else None,
        "min_center_distance_m": min(
            (m.center_distance for m in rollout.pairs.values()), default=np.inf
        ),
        "min_point_to_shape_m": rollout.min_pairwise_distance() if rollout.pairs else np.inf,
        "min_altitude_m": min(
            (float(np.min(np.asarray(x)[:, 2])) for x in rollout.states.values()), default=np.nan
        ),
        "max_tilt_rad": max(tilts.values(), default=None),
        "fallbacks": sum(v["fallbacks"] for v in agents.values()),
        # Their mean over the agents: the risk.calibration_start a next run can take on.
        "calibrated_theta_mean": _mean_theta(agents),
        "certified_share": sum(v["certified"] for v in agents.values()) / max(len(all_times), 1),
        "time_budget_cuts": sum(v["time_budget_cuts"] for v in agents.values()),
        "budget_overrun_max_ms": _overrun_ms(all_times, budget),
        # The hard budget's yardstick: a period may overrun it by its own longest QP, no more.
        "qp_time_max_ms": max((v["qp_time_max_ms"] for v in agents.values()), default=0.0),
        "over_budget_plus_qp": None
        if budget is None
        else sum(v["over_budget_plus_qp"] for v in agents.values()),
        "failures": {k: int(v) for k, v in sorted(failures.items())},
        "deadlocked_agents": sum(v["deadlock_s"] > 0 for v in agents.values()),
        # Solves that took longer than the control period (a deadline a robot would miss).
        "over_period": int(np.sum(all_times > _period(rollout))),
        "solve_time": solve_time_stats(all_times),
        "pairs": pairs,
        "agents": agents,
        "plant": rollout.plant_report,
    }


def _beyond_one_qp(solve_s: np.ndarray, qp_s: np.ndarray, budget: float | None) -> int | None:
    """How many periods took longer than the time budget plus their own longest QP (the hard
    budget's bound: every stage looks at the deadline before it starts); None: no budget."""
    if budget is None:
        return None
    return int(np.sum(solve_s > budget + qp_s))


def _overrun_ms(solve_times: np.ndarray, budget: float | None) -> float | None:
    """The largest solve time beyond the time budget [ms] (0 when none overran; None: unknown)."""
    if budget is None or not len(solve_times):
        return None
    return float(max(0.0, 1e3 * (np.max(solve_times) - budget)))
