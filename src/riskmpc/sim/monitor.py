"""What every plant measures the same way: commands in, closest approaches, goals, status.

A plant integrates its robots over one control period, converts the 1 ms samples to the MPC
model's state layout, and hands them to `RunMonitor.update`; the paper's point-to-shape collision
metric, the goal bookkeeping and the exit status are computed here once for all plants.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from riskmpc.config import AgentConfig, ObstacleConfig, SimConfig
from riskmpc.dynamics import Dynamics
from riskmpc.geometry import box, box_point_distance, polytope_distance
from riskmpc.geometry.polytope import yawed_box_distance
from riskmpc.types import ExitStatus, FloatArray

__all__ = [
    "CommandError",
    "ContactMetrics",
    "MonitoredPlant",
    "ObstacleMetrics",
    "PairMetrics",
    "RunMonitor",
    "StepInfo",
    "checked_commands",
]

# A command may exceed its bound by this share of the bound's range before it counts as out of
# range (solver tolerances: OSQP's default eps_abs is 1e-3 against a 0.6 N m yaw range); within
# it, the command is clipped to the bound.
_BOUND_SLACK = 1e-2


class CommandError(ValueError):
    """A command a plant refuses (wrong shape, not finite, out of range); names the agent."""

    def __init__(self, agent_id: str, message: str) -> None:
        self.agent_id = agent_id
        super().__init__(f"agent '{agent_id}': {message}")


@dataclass
class PairMetrics:
    """Closest approach of one unordered pair over a run.

    Attributes:
        center_distance: Minimum centre-to-centre distance [m].
        point_to_shape: Minimum over both directions of dist(z_a, O_b) and dist(z_b, O_a) [m].
        collision_time: First time [s] of a collision, or None.
    """

    center_distance: float = np.inf
    point_to_shape: float = np.inf
    collision_time: float | None = None


@dataclass
class ObstacleMetrics:
    """Closest approach of one robot's centre to one static obstacle over a run.

    Attributes:
        point_to_shape: Minimum of dist(z_i, obstacle) [m] (0 inside).
        collision_time: First time [s] the centre was inside the obstacle, or None.
    """

    point_to_shape: float = np.inf
    collision_time: float | None = None


@dataclass
class ContactMetrics:
    """Physical contacts a physics plant detected, counted in plant steps (1 ms each).

    Attributes:
        robot_robot_steps: Plant steps with at least one contact between two robots.
        robot_ground_steps: Plant steps with at least one robot touching the floor.
        robot_obstacle_steps: Plant steps with at least one robot touching an obstacle.
        first_robot_robot_s: Time of the first robot-robot contact [s], or None.
        first_robot_ground_s: Time of the first robot-floor contact [s], or None.
        first_robot_obstacle_s: Time of the first robot-obstacle contact [s], or None.
        by_pair: Plant steps with contact per "a-b" robot pair, "a-floor" or "a-obstacle<k>".
    """

    robot_robot_steps: int = 0
    robot_ground_steps: int = 0
    robot_obstacle_steps: int = 0
    first_robot_robot_s: float | None = None
    first_robot_ground_s: float | None = None
    first_robot_obstacle_s: float | None = None
    by_pair: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class StepInfo:
    """Per-step information: time after the step and the 1 ms trajectories of the step."""

    time: float
    trajectories: dict[str, FloatArray] = field(repr=False)  # id -> (n_sub+1, n_x)


def checked_commands(
    dynamics: Dynamics, ids: list[str], commands: Mapping[str, object]
) -> dict[str, FloatArray]:
    """Every agent's command as a finite (n_u,) array clipped to the model's input bounds.

    Raises:
        CommandError: an agent's command is missing, of the wrong shape, not finite, or beyond
            a bound by more than 1 % of the bound's range.
    """
    span = dynamics.u_ub - dynamics.u_lb
    slack = _BOUND_SLACK * np.where(np.isfinite(span), span, 0.0)
    out = {}
    for a in ids:
        if a not in commands:
            raise CommandError(a, "no command given")
        u = np.asarray(commands[a], dtype=float).reshape(-1)
        if u.shape != (dynamics.n_u,):
            raise CommandError(a, f"command must have {dynamics.n_u} elements, got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise CommandError(a, f"command is not finite: {u}")
        bad = (u < dynamics.u_lb - slack) | (u > dynamics.u_ub + slack)
        if bad.any():
            names = [dynamics.input_names[i] for i in np.flatnonzero(bad)]
            raise CommandError(
                a,
                f"command {u} out of range in {names} "
                f"(bounds {dynamics.u_lb.tolist()} .. {dynamics.u_ub.tolist()})",
            )
        out[a] = np.clip(u, dynamics.u_lb, dynamics.u_ub)
    return out


class RunMonitor:
    """Pair metrics, goal times, path lengths and the exit status of a multi-robot run.

    Collision model (docs/method.md): "point" — an agent's centre enters another's shape;
    "shapes" — two agents' boxes intersect (checked at every control period's end). An agent's
    centre inside a static obstacle is a collision under either model.
    """

    def __init__(
        self,
        dynamics: Dynamics,
        agents: list[AgentConfig],
        sim: SimConfig,
        obstacles: Sequence[ObstacleConfig] = (),
    ) -> None:
        self.dynamics = dynamics
        self.config = sim
        self._obstacles = list(obstacles)
        self.obstacles: dict[tuple[str, int], ObstacleMetrics] = {}
        self.ids = [a.id for a in agents]
        self._sizes = {a.id: np.asarray(a.shape_size, float) for a in agents}
        self._goals = {a.id: np.asarray(a.goal, float) for a in agents}
        self.pairs: dict[tuple[str, str], PairMetrics] = {}
        self.goal_times: dict[str, float | None] = {}
        self.path_length: dict[str, float] = {}
        self.lowest_altitude = np.inf  # [m], over every plant sample of every robot
        # Roll and pitch, where the model has them: the largest |angle| per robot [rad].
        names = dynamics.state_names
        self._tilt = [names.index(n) for n in ("phi", "theta") if n in names]
        self.max_tilt: dict[str, float] = {}

    def reset(self, states: Mapping[str, FloatArray]) -> None:
        """Start a run from `states` (n_x,) per agent at time 0."""
        self.pairs = {
            (a, b): PairMetrics() for i, a in enumerate(self.ids) for b in self.ids[i + 1 :]
        }
        self._pair_keys = list(self.pairs)
        self._pair_index = (
            np.array([self.ids.index(a) for a, _ in self._pair_keys], dtype=int),
            np.array([self.ids.index(b) for _, b in self._pair_keys], dtype=int),
        )
        self._closest = (np.full(len(self.pairs), np.inf), np.full(len(self.pairs), np.inf))
        self.goal_times = {a: None for a in self.ids}
        self.path_length = {a: 0.0 for a in self.ids}
        z = self.dynamics.position_index.start + 2
        self.lowest_altitude = min(float(np.asarray(x)[z]) for x in states.values())
        self.max_tilt = {a: 0.0 for a in self.ids} if self._tilt else {}
        self.obstacles = {
            (a, k): ObstacleMetrics() for a in self.ids for k in range(len(self._obstacles))
        }
        self._check({a: np.asarray(x)[None, :] for a, x in states.items()}, np.array([0.0]))

    def update(self, trajectories: Mapping[str, FloatArray], times: FloatArray) -> ExitStatus:
        """Account for one control period.

        Args:
            trajectories: Per agent, the states (n, n_x) at `times`, first row the period's start.
            times: Sample times [s], shape (n,); the last one is the plant time after the step.

        Returns:
            COLLISION, GOAL_REACHED (every agent within goal_tolerance), TIME_LIMIT or RUNNING.
        """
        pos_index = self.dynamics.position_index
        for a in self.ids:
            pos = trajectories[a][:, pos_index]
            self.path_length[a] += float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1)))
            self.lowest_altitude = min(self.lowest_altitude, float(pos[:, 2].min()))
            if self._tilt:
                tilt = float(np.abs(trajectories[a][:, self._tilt]).max())
                self.max_tilt[a] = max(self.max_tilt[a], tilt)
        collided = self._check(trajectories, times)
        now = float(times[-1])
        for a in self.ids:
            reached = np.linalg.norm(trajectories[a][-1, pos_index] - self._goals[a])
            if reached <= self.config.goal_tolerance and self.goal_times[a] is None:
                self.goal_times[a] = now
            elif reached > self.config.goal_tolerance:
                self.goal_times[a] = None
        if collided:
            return ExitStatus.COLLISION
        if all(t is not None for t in self.goal_times.values()):
            return ExitStatus.GOAL_REACHED
        if now >= self.config.t_final - 1e-9:
            return ExitStatus.TIME_LIMIT
        return ExitStatus.RUNNING

    def _check(self, trajectories: Mapping[str, FloatArray], times: FloatArray) -> bool:
        """Update pair metrics from (n, n_x) trajectories sampled at `times`; True on collision.

        Every pair at every sample in one array operation (a swarm of 64 has 2016 pairs).
        """
        pos_index, collided = self.dynamics.position_index, False
        if self.pairs:
            first, second = self._pair_index
            P = np.stack([trajectories[a][:, pos_index] for a in self.ids])  # (N, S, 3)
            yaws = np.stack([self.dynamics.yaws(trajectories[a]) for a in self.ids])  # (N, S)
            halves = np.stack([self._sizes[a] / 2 for a in self.ids])
            rel = P[first] - P[second]  # z_a - z_b, (M, S, 3)
            centre = np.linalg.norm(rel, axis=-1)
            # dist(z_a, O_b): the offset in b's body frame; dist(z_b, O_a) likewise (the box is
            # symmetric, so the sign of the offset does not matter).
            point_to_shape = np.minimum(
                yawed_box_distance(rel, yaws[second], halves[second]),
                yawed_box_distance(rel, yaws[first], halves[first]),
            )
            hit = point_to_shape <= 0.0
            if self.config.collision == "shapes":
                radius = np.linalg.norm(halves, axis=1)
                maybe = centre[:, -1] <= radius[first] + radius[second]
                for m in np.flatnonzero(maybe):
                    a, b = self.ids[first[m]], self.ids[second[m]]
                    hit[m, -1] |= self._shapes_touch(trajectories[a][-1], trajectories[b][-1], a, b)
            closest_centre, closest_shape = centre.min(axis=1), point_to_shape.min(axis=1)
            changed = (
                (closest_centre < self._closest[0]) | (closest_shape < self._closest[1])
            ) | hit.any(axis=1)
            self._closest = (
                np.minimum(self._closest[0], closest_centre),
                np.minimum(self._closest[1], closest_shape),
            )
            for m in np.flatnonzero(changed):
                metrics = self.pairs[self._pair_keys[m]]
                metrics.center_distance = float(self._closest[0][m])
                metrics.point_to_shape = float(self._closest[1][m])
                if hit[m].any():
                    collided = True
                    if metrics.collision_time is None:
                        metrics.collision_time = float(times[int(np.argmax(hit[m]))])
        for (a, k), at_obstacle in self.obstacles.items():
            obstacle = self._obstacles[k]
            c, s = np.cos(obstacle.yaw), np.sin(obstacle.yaw)
            rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            gap = np.atleast_1d(
                box_point_distance(
                    trajectories[a][:, pos_index], obstacle.size, obstacle.center, rotation
                )
            )
            at_obstacle.point_to_shape = min(at_obstacle.point_to_shape, float(gap.min()))
            if np.any(gap <= 0.0):
                collided = True
                if at_obstacle.collision_time is None:
                    at_obstacle.collision_time = float(times[int(np.argmax(gap <= 0.0))])
        return collided

    def report(self) -> dict[str, object]:
        """The lowest altitude and the largest roll or pitch per robot at any plant sample, and
        the obstacle metrics, JSON-ready."""
        out: dict[str, object] = {"min_altitude_plant_m": self.lowest_altitude}
        if self.max_tilt:
            out["max_tilt_rad"] = dict(self.max_tilt)
        if not self.obstacles:
            return out
        return {
            **out,
            "obstacles": {
                f"{a}-obstacle{k}": {
                    "min_point_to_shape_m": m.point_to_shape,
                    "collision_time_s": m.collision_time,
                }
                for (a, k), m in self.obstacles.items()
            },
        }

    def _shapes_touch(self, xa: FloatArray, xb: FloatArray, a: str, b: str) -> bool:
        pos, dyn = self.dynamics.position_index, self.dynamics
        shape_a = box(self._sizes[a], xa[pos], yaw=dyn.yaw(xa))
        shape_b = box(self._sizes[b], xb[pos], yaw=dyn.yaw(xb))
        return polytope_distance(shape_a, shape_b) <= 0.0


class MonitoredPlant:
    """The `Plant` contract's metric attributes, read from the plant's `RunMonitor`."""

    _monitor: RunMonitor

    @property
    def pairs(self) -> dict[tuple[str, str], PairMetrics]:
        return self._monitor.pairs

    @property
    def goal_times(self) -> dict[str, float | None]:
        return self._monitor.goal_times

    @property
    def path_length(self) -> dict[str, float]:
        return self._monitor.path_length
