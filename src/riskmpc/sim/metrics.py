"""Run metrics: closest approaches, collisions, time to goal, path length, solve statistics."""

from __future__ import annotations

from typing import Any

import numpy as np

from riskmpc.sim.loop import Rollout

__all__ = ["solve_time_stats", "summarize"]


def solve_time_stats(times_s: np.ndarray) -> dict[str, float]:
    """Median, p95, mean, std and max of solve times, in milliseconds."""
    ms = 1e3 * np.asarray(times_s, dtype=float)
    if ms.size == 0:
        return {k: float("nan") for k in ("median_ms", "p95_ms", "mean_ms", "std_ms", "max_ms")}
    return {
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "mean_ms": float(ms.mean()),
        "std_ms": float(ms.std()),
        "max_ms": float(ms.max()),
    }


def _period(rollout: Rollout) -> float:
    """The control period [s] (inf for a run of one instant)."""
    return rollout.times[1] - rollout.times[0] if len(rollout.times) > 1 else np.inf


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
    for a, steps in rollout.steps.items():
        statuses = [s.result.status for s in steps]
        agents[a] = {
            "time_to_goal_s": rollout.goal_times.get(a),
            "min_altitude_m": float(np.min(np.asarray(rollout.states[a])[:, 2])),
            "path_length_m": rollout.path_length.get(a),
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
            "solve_time": solve_time_stats(np.array([s.result.solve_time_s for s in steps])),
            "mean_constrained_neighbours": float(np.mean([s.constrained_neighbours for s in steps]))
            if steps
            else 0.0,
            "pruning_resolves": sum(s.result.pruning_resolves for s in steps),
            "certified": sum(s.result.certified for s in steps),
            "time_budget_cuts": sum("(time budget)" in s.result.solver_status for s in steps),
            "median_iterations": float(np.median([s.result.iterations for s in steps]))
            if steps
            else 0,
        }
    all_times = np.concatenate(
        [[s.result.solve_time_s for s in steps] for steps in rollout.steps.values()]
    )
    return {
        "exit_status": rollout.exit_status.value,
        "collision": rollout.collided,
        "duration_s": rollout.times[-1],
        "min_center_distance_m": min(m.center_distance for m in rollout.pairs.values()),
        "min_point_to_shape_m": rollout.min_pairwise_distance(),
        "min_altitude_m": min(
            (float(np.min(np.asarray(x)[:, 2])) for x in rollout.states.values()), default=np.nan
        ),
        "fallbacks": sum(v["fallbacks"] for v in agents.values()),
        "certified_share": sum(v["certified"] for v in agents.values()) / max(len(all_times), 1),
        "time_budget_cuts": sum(v["time_budget_cuts"] for v in agents.values()),
        # Solves that took longer than the control period (a deadline a robot would miss).
        "over_period": int(np.sum(all_times > _period(rollout))),
        "solve_time": solve_time_stats(all_times),
        "pairs": pairs,
        "agents": agents,
        "plant": rollout.plant_report,
    }
