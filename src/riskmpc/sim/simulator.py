"""Numerical simulator: every agent's nonlinear plant at 1 ms under zero-order hold; collisions.

The simulator steps plants and checks geometry; it never calls a solver.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import permutations

import numpy as np
from scipy.spatial.transform import Rotation

from riskmpc.config import AgentConfig, SimConfig
from riskmpc.dynamics import Dynamics, simulate_zoh
from riskmpc.geometry import box, box_point_distance, polytope_distance
from riskmpc.types import ExitStatus, FloatArray

__all__ = ["NumericalSimulator", "PairMetrics", "StepInfo"]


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


@dataclass(frozen=True)
class StepInfo:
    """Per-step information: time after the step and the 1 ms trajectories of the step."""

    time: float
    trajectories: dict[str, FloatArray] = field(repr=False)  # id -> (n_sub+1, n_x)


class NumericalSimulator:
    """Synchronous multi-agent simulator (paper Sec. III: 1 ms plant, 0.1 s ZOH).

    Collision model (shared MISSION.md): "point" — an agent's centre enters another's shape;
    "shapes" — two agents' boxes intersect (checked at every control period's end).
    """

    def __init__(
        self,
        dynamics: Dynamics,
        agents: list[AgentConfig],
        sim: SimConfig,
        control_dt: float,
    ) -> None:
        self.dynamics = dynamics
        self.agents = list(agents)
        self.config = sim
        self.control_dt = control_dt
        self.ids = [a.id for a in agents]
        self._sizes = {a.id: np.asarray(a.shape_size, float) for a in agents}
        self._goals = {a.id: np.asarray(a.goal, float) for a in agents}
        self.states: dict[str, FloatArray] = {}
        self.time = 0.0
        self.pairs: dict[tuple[str, str], PairMetrics] = {}
        self.goal_times: dict[str, float | None] = {}
        self.path_length: dict[str, float] = {}

    def reset(self, seed: int | None = None) -> dict[str, FloatArray]:
        """Place every agent at rest at its start; returns the true states.

        `seed` is accepted for the common simulator contract; the numerical plant is noise-free.
        """
        del seed
        self.time = 0.0
        self.states = {
            a.id: self.dynamics.hover_state(np.asarray(a.start, float), a.start_yaw)
            for a in self.agents
        }
        self.pairs = {
            (a, b): PairMetrics() for i, a in enumerate(self.ids) for b in self.ids[i + 1 :]
        }
        self.goal_times = {a: None for a in self.ids}
        self.path_length = {a: 0.0 for a in self.ids}
        self._check({a: x[None, :] for a, x in self.states.items()}, np.array([0.0]))
        return dict(self.states)

    def step(
        self, commands: dict[str, FloatArray]
    ) -> tuple[dict[str, FloatArray], ExitStatus, StepInfo]:
        """Hold each command for one control period while the plants integrate at plant_dt."""
        trajectories = {}
        for a in self.ids:
            u = np.clip(np.asarray(commands[a], float), self.dynamics.u_lb, self.dynamics.u_ub)
            traj = simulate_zoh(
                self.dynamics, self.states[a], u, self.control_dt, self.config.plant_dt
            )
            trajectories[a] = traj
            pos = traj[:, self.dynamics.position_index]
            self.path_length[a] += float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1)))
            self.states[a] = traj[-1].copy()
        n = next(iter(trajectories.values())).shape[0]
        times = self.time + np.linspace(0.0, self.control_dt, n)
        self.time = float(times[-1])
        collided = self._check(trajectories, times)
        for a in self.ids:
            reached = np.linalg.norm(self.states[a][self.dynamics.position_index] - self._goals[a])
            if reached <= self.config.goal_tolerance and self.goal_times[a] is None:
                self.goal_times[a] = self.time
            elif reached > self.config.goal_tolerance:
                self.goal_times[a] = None
        if collided:
            status = ExitStatus.COLLISION
        elif all(t is not None for t in self.goal_times.values()):
            status = ExitStatus.GOAL_REACHED
        elif self.time >= self.config.t_final - 1e-9:
            status = ExitStatus.TIME_LIMIT
        else:
            status = ExitStatus.RUNNING
        return dict(self.states), status, StepInfo(self.time, trajectories)

    def _check(self, trajectories: dict[str, FloatArray], times: FloatArray) -> bool:
        """Update pair metrics from (n, n_x) trajectories sampled at `times`; True on collision."""
        pos_index, collided = self.dynamics.position_index, False
        for (a, b), metrics in self.pairs.items():
            pa, pb = trajectories[a][:, pos_index], trajectories[b][:, pos_index]
            centre = np.linalg.norm(pa - pb, axis=1)
            directed = [
                self._point_to_box(trajectories[me], trajectories[other], self._sizes[other])
                for me, other in permutations((a, b))
            ]
            point_to_shape = np.minimum(*directed)
            metrics.center_distance = min(metrics.center_distance, float(centre.min()))
            metrics.point_to_shape = min(metrics.point_to_shape, float(point_to_shape.min()))
            hit = point_to_shape <= 0.0
            if self.config.collision == "shapes":
                hit[-1] |= self._shapes_touch(a, b, trajectories, -1)
            if hit.any():
                collided = True
                if metrics.collision_time is None:
                    metrics.collision_time = float(times[int(np.argmax(hit))])
        return collided

    def _point_to_box(self, me: FloatArray, other: FloatArray, size: FloatArray) -> FloatArray:
        """dist(z_me(t), O_other(t)) at every sample; the box turns with the other's yaw."""
        pos = self.dynamics.position_index
        yaws = np.array([self.dynamics.yaw(x) for x in other])
        rel = me[:, pos] - other[:, pos]
        # Express the offset in the other's body frame (inverse yaw rotation), then the box is
        # axis-aligned at the origin.
        local = Rotation.from_euler("z", -yaws[:, None]).apply(rel)
        return np.atleast_1d(box_point_distance(local, size, np.zeros(3)))

    def _shapes_touch(self, a: str, b: str, trajectories: dict[str, FloatArray], k: int) -> bool:
        pos = self.dynamics.position_index
        xa, xb = trajectories[a][k], trajectories[b][k]
        shape_a = box(self._sizes[a], xa[pos], yaw=self.dynamics.yaw(xa))
        shape_b = box(self._sizes[b], xb[pos], yaw=self.dynamics.yaw(xb))
        return polytope_distance(shape_a, shape_b) <= 0.0
