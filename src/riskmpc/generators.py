"""Swarm benchmark scenarios: the antipodal circle and a pillar forest, as validated scenarios.

- Circle (RVO2, MADER, GCBF+): N robots on a circle at height z, each flying to the antipodal
  point. The radius gives `spacing` metres of arc between neighbours, and is never under 8 m.
- Forest: N robots cross a square field of M pillars in two orthogonal streams (half along +x,
  half along +y), pillars placed at random (seeded) with a clear gap between them and away from
  one another.

Both return the raw scenario data (a dict), validated by `riskmpc.config`, so that the same
data is what `riskmpc scenario` writes to YAML.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from riskmpc.config import ScenarioConfig, scenario_from_dict

__all__ = ["circle_scenario", "forest_scenario", "scenario_yaml"]

# The scenario JSON Schema (`riskmpc schema`), as shipped beside the scenarios; an editor finds it
# when the file is written into scenarios/ (elsewhere, `riskmpc schema --out` puts a copy there).
SCHEMA_NAME = "scenario.schema.json"
# The benchmark's robot: a 1 m cube to the others (each robot is a point to itself).
ROBOT_SIZE = (1.0, 1.0, 1.0)
MIN_CIRCLE_RADIUS_M = 8.0
# Pillars: square cross-section [m] and height [m] (taller than any flight level).
PILLAR_SIDE_M = 0.5
PILLAR_HEIGHT_M = 6.0
# The 8-robot forest's density: 20 pillars in a 12 m field.
_AREA_PER_PILLAR_M2 = 7.2


def _time_limit(distance_m: float, max_speed: float) -> float:
    """Room for detours and waiting: 25 s plus three times the straight flight at full speed."""
    return float(min(3600.0, round(25.0 + 3.0 * distance_m / max_speed)))


def circle_scenario(
    n_agents: int,
    radius: float | None = None,
    spacing: float = 2.5,
    height: float = 1.5,
    seed: int = 0,
    jitter_m: float = 0.1,
    max_speed: float = 2.0,
) -> dict[str, Any]:
    """The antipodal circle of `n_agents` robots.

    Args:
        n_agents: Robots, 2..64.
        radius: Circle radius [m]; None: the larger of 8 m and n_agents * spacing / (2 pi).
        spacing: Arc between neighbouring starts [m] when the radius is chosen.
        height: Flight level z [m].
        seed: Seed of the scenario (noise streams) and of the start jitter; seed 0 has none.
        jitter_m: Largest random offset of each start and goal in x and y [m] (seed > 0 only),
            which breaks the circle's symmetry as the benchmarks' perturbations do.
        max_speed: Speed bound per axis [m/s].

    Returns:
        Raw scenario data, already validated.
    """
    if not 2 <= n_agents <= 64:
        raise ValueError(f"--agents: must be in 2..64, got {n_agents}")
    if radius is None:
        radius = max(MIN_CIRCLE_RADIUS_M, n_agents * spacing / (2 * np.pi))
    rng = np.random.default_rng(seed)
    offsets = (
        rng.uniform(-jitter_m, jitter_m, (n_agents, 2, 2)) if seed else np.zeros((n_agents, 2, 2))
    )
    agents = []
    for k in range(n_agents):
        angle = 2 * np.pi * k / n_agents
        start = radius * np.array([np.cos(angle), np.sin(angle)])
        start_xy, goal_xy = start + offsets[k, 0], -start + offsets[k, 1]
        agents.append(
            {
                "id": f"a{k + 1}",
                "start": [round(float(v), 4) for v in (*start_xy, height)],
                "goal": [round(float(v), 4) for v in (*goal_xy, height)],
                "shape_size": list(ROBOT_SIZE),
            }
        )
    data = {
        "name": f"circle{n_agents}",
        "description": f"{n_agents} robots swap to the antipodal points of a circle of radius "
        f"{radius:.2f} m (the RVO2 / MADER benchmark).",
        "seed": int(seed),
        "model": {"kind": "quadrotor", "max_speed": float(max_speed)},
        "agents": agents,
        "sim": {"t_final": _time_limit(2 * radius, max_speed), "goal_tolerance": 0.3},
    }
    scenario_from_dict(data)
    return data


def forest_scenario(
    n_agents: int,
    n_pillars: int,
    seed: int = 0,
    field_m: float | None = None,
    height: float = 1.5,
    max_speed: float = 2.0,
    goal_stagger_m: float = 0.0,
) -> dict[str, Any]:
    """Two orthogonal streams of robots through a field of pillars.

    Half the robots (rounded up) fly along +x, the others along +y, each line of starts 2 m
    outside the field and spread over its width; every goal is 2 m beyond the opposite side, and
    every second lane's `goal_stagger_m` farther.

    Neighbouring lanes are 1.94 m apart with 16 robots and 40 pillars. At σ = 0.3 m of noise
    that is about the margin two robots keep (a 1 m cube plus d_min plus the error samples'
    tail): without a stagger, they did not all hold their goals at once (docs/results.md).

    Args:
        n_agents: Robots, 2..64.
        n_pillars: Pillars, 0..60 (0.5 m square, 6 m tall boxes).
        seed: Seed of the pillars' placement and of the scenario.
        field_m: Side of the square field [m], centred at the origin; None: 12 m, or more
            for more than 20 pillars (the 8-robot benchmark's density, 7.2 m^2 per pillar).
        height: Flight level z [m].
        max_speed: Speed bound per axis [m/s].
        goal_stagger_m: How much farther out every second lane's goal lies [m], >= 0; then
            neighbouring goals are sqrt(lane spacing^2 + stagger^2) apart.

    Raises:
        ValueError: a count or the stagger is out of range, or the pillars do not fit.
    """
    if not 2 <= n_agents <= 64:
        raise ValueError(f"--agents: must be in 2..64, got {n_agents}")
    if not 0 <= n_pillars <= 60:
        raise ValueError(f"--pillars: must be in 0..60, got {n_pillars}")
    if not (np.isfinite(goal_stagger_m) and 0.0 <= goal_stagger_m <= 20.0):
        raise ValueError(f"--goal-stagger: must be in 0..20 m, got {goal_stagger_m}")
    if field_m is None:
        field_m = max(12.0, round(float(np.sqrt(_AREA_PER_PILLAR_M2 * n_pillars)), 1))
    half = field_m / 2
    n_x = (n_agents + 1) // 2
    n_y = n_agents - n_x
    agents: list[dict[str, Any]] = []

    def lane(count: int) -> np.ndarray:
        # Lanes spread over the field's middle 80 %, offset so the two streams' lanes differ.
        return np.linspace(-0.8 * half, 0.8 * half, count) if count > 1 else np.zeros(1)

    def beyond(k: int) -> float:
        return half + 2.0 + (goal_stagger_m if k % 2 else 0.0)

    for k, c in enumerate(lane(n_x)):
        agents.append({"start": [-half - 2.0, c, height], "goal": [beyond(k), c, height]})
    for k, c in enumerate(lane(n_y)):
        agents.append(
            {"start": [c + 0.35, -half - 2.0, height], "goal": [c + 0.35, beyond(k), height]}
        )
    for k, a in enumerate(agents):
        a["id"] = f"a{k + 1}"
        a["start"] = [round(float(v), 4) for v in a["start"]]
        a["goal"] = [round(float(v), 4) for v in a["goal"]]
        a["shape_size"] = list(ROBOT_SIZE)
    pillars = _place_pillars(n_pillars, half, np.random.default_rng(seed))
    data = {
        "name": f"forest{n_agents}",
        "description": f"{n_agents} robots cross a {field_m:g} m field of {n_pillars} pillars "
        "in two orthogonal streams.",
        "seed": int(seed),
        "model": {"kind": "quadrotor", "max_speed": float(max_speed)},
        "agents": agents,
        "sim": {"t_final": _time_limit(field_m + 4.0, max_speed), "goal_tolerance": 0.3},
        "world": {
            "obstacles": [
                {
                    "center": [round(float(x), 4), round(float(y), 4), PILLAR_HEIGHT_M / 2],
                    "size": [PILLAR_SIDE_M, PILLAR_SIDE_M, PILLAR_HEIGHT_M],
                }
                for x, y in pillars
            ]
        },
    }
    scenario_from_dict(data)
    return data


def _place_pillars(count: int, half: float, rng: np.random.Generator) -> np.ndarray:
    """Pillar centres in [-half + 1, half - 1]^2, at least 1.8 m apart (centre to centre)."""
    placed: list[np.ndarray]
    gap, edge, placed = 1.8, half - 1.0, []
    for _ in range(200_000):
        if len(placed) == count:
            break
        p = rng.uniform(-edge, edge, 2)
        if all(np.linalg.norm(p - q) >= gap for q in placed):
            placed.append(p)
    if len(placed) < count:
        raise ValueError(
            f"--pillars: {count} pillars do not fit a {2 * half:g} m field at 1.8 m apart "
            f"(placed {len(placed)})"
        )
    return np.array(placed).reshape(-1, 2)


def _flow(item: dict[str, Any]) -> str:
    """One mapping as a single YAML flow line, keys in their given order."""
    import yaml

    return yaml.safe_dump(item, default_flow_style=True, sort_keys=False, width=1000).strip()


def scenario_yaml(data: dict[str, Any]) -> str:
    """Scenario data as YAML text (one agent or obstacle per line), after validating it."""
    import yaml

    config: ScenarioConfig = scenario_from_dict(data)
    head = {k: v for k, v in data.items() if k not in ("agents", "world")}
    lines = [
        f"# yaml-language-server: $schema={SCHEMA_NAME}",
        f"# {config.description}",
        "# Written by `riskmpc scenario`; every setting not given here takes its default.",
        yaml.safe_dump(head, sort_keys=False, default_flow_style=None, width=1000).rstrip(),
        "agents:",
    ]
    lines += [f"  - {_flow(a)}" for a in data["agents"]]
    obstacles = data.get("world", {}).get("obstacles", [])
    if obstacles:
        lines += ["world:", "  obstacles:"]
        lines += [f"    - {_flow(o)}" for o in obstacles]
    return "\n".join(lines) + "\n"
