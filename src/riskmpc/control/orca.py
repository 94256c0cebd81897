"""ORCA (optimal reciprocal collision avoidance, van den Berg et al. 2011) as a baseline controller.

The planner people reach for first in swarms: every robot picks, each period, the velocity
closest to its preferred one (towards its goal at the speed bound) among those that avoid every
neighbour for `time_horizon_s`, assuming each neighbour takes half the effort (RVO2, through
`pyrvo`). It is 2-D: the robots are discs in the horizontal plane, of radius the half diagonal
of their box's footprint plus d_min / 2 (so two discs apart keep the boxes d_min apart), and
each holds its goal's altitude. The velocity is flown by the model's own velocity loop
(`Dynamics.velocity_input`, the cascade of the braking law with a set velocity), so the
quadrotor's attitude dynamics stand between ORCA's choice and its realisation.

Counted per period (`ControlResult.failures`):
- `orca_unreachable`: the new velocity differs from the present one by more than the velocity
  loop can change in one period (its tilt cap): ORCA assumes an instant change;
- `orca_infeasible`: the velocity breaks one of ORCA's own half-planes (RVO2 then minimises the
  largest violation: no collision-free velocity was left).

`certified` says whether the period's plan (the velocity loop rolled out over the horizon)
passes the paper's DR-CVaR check against the same forecasts the other methods get: a measurement
of ORCA's plans, not a constraint on them.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from riskmpc.config import MPCConfig, ObstacleConfig
from riskmpc.control.certificate import InflatedForecasts, certify
from riskmpc.control.protocol import ControlResult, PeriodProblem, SolveRecord
from riskmpc.dynamics import Dynamics, rk4_step
from riskmpc.types import FloatArray, Mode, SolverPath, SolveStatus

__all__ = ["OrcaController"]

_ALTITUDE_GAIN = 1.0  # 1/s: vertical velocity set-point per metre of altitude error
_TRACKING_GAIN = 2.5  # 1/s: the velocity loop's horizontal gain (the braking law has 1)
_ORCA_TOL = 1e-6  # [m/s] slack on ORCA's half-planes before a velocity counts as infeasible


class _Name:
    """What the run record names the collision constraint."""

    name = "orca"


class OrcaController:
    """ORCA velocities flown by the model's velocity loop; satisfies `riskmpc.control.Controller`.

    Args:
        dynamics: The robot model (its velocity loop flies ORCA's velocity).
        config: Horizon and dt (the period ORCA plans for; the plan rolled out over T steps).
        own_size: This robot's box side lengths [m], (3,).
        d_min: The safety margin [m]; half of it goes into each disc.
        floor_z: The floor bound z_floor + clearance [m] the velocity loop keeps; None: none.
        obstacles: Static boxes, as ORCA polygons (their footprints).
        max_speed: ORCA's speed bound [m/s].
        time_horizon_s: How far ahead ORCA keeps velocities collision-free [s].
        neighbour_dist_m: Neighbours farther than this are ignored by ORCA [m].
        max_neighbours: The most neighbours ORCA considers, nearest first.
    """

    solver_path = SolverPath.ORCA
    n_neighbours = None

    def __init__(
        self,
        dynamics: Dynamics,
        config: MPCConfig,
        own_size: Sequence[float],
        d_min: float,
        floor_z: float | None,
        obstacles: Sequence[ObstacleConfig] = (),
        max_speed: float = 2.0,
        time_horizon_s: float = 2.0,
        neighbour_dist_m: float = 10.0,
        max_neighbours: int = 16,
    ) -> None:
        try:
            import pyrvo  # noqa: F401
        except ImportError as exc:
            raise ImportError(
                f"risk.mode orca needs pyrvo: pip install 'riskmpc[baselines]' ({exc})"
            ) from None
        self.dynamics, self.config = dynamics, config
        self.radius = float(np.linalg.norm(np.asarray(own_size, float)[:2]) / 2 + d_min / 2)
        self.floor_z, self.obstacles = floor_z, tuple(obstacles)
        self.max_speed, self.time_horizon_s = float(max_speed), float(time_horizon_s)
        self.neighbour_dist_m, self.max_neighbours = float(neighbour_dist_m), int(max_neighbours)
        self._rollout = rk4_step(dynamics, config.dt)
        # How much the velocity loop can change the velocity in one period [m/s].
        self._reach = dynamics.velocity_loop_accel * config.dt

    @property
    def constraint(self) -> Any:
        return _Name()

    def reset(self) -> None:
        """ORCA keeps nothing from period to period."""

    def snapshot(self) -> None:
        """ORCA keeps nothing from period to period: nothing to save."""

    def restore(self, state: object) -> None:
        """ORCA keeps nothing from period to period: nothing to restore."""

    def replay(self, audit: Mapping[str, FloatArray], step: int) -> ControlResult:
        """ORCA has nothing to solve again: always a ValueError (see `Controller.replay`)."""
        raise ValueError(
            "replay: an ORCA run has no solve to repeat (its record holds the state and the "
            "velocity set-point of each period)"
        )

    def step(self, problem: PeriodProblem) -> ControlResult:
        """ORCA's velocity for this period, flown by the velocity loop (`Controller.step`)."""
        from pyrvo import RVOSimulator

        start = time.perf_counter()
        dyn, dt, T = self.dynamics, self.config.dt, self.config.horizon
        x0, goal_state, neighbours = (
            np.asarray(problem.x0, float),
            problem.goal_state,
            list(problem.neighbours),
        )
        theta, alpha, d_min = problem.theta, problem.alpha, problem.d_min
        position, velocity = x0[dyn.position_index], x0[dyn.velocity_index]
        sim = RVOSimulator()
        sim.set_time_step(dt)
        sim.set_agent_defaults(
            self.neighbour_dist_m,
            self.max_neighbours,
            self.time_horizon_s,
            self.time_horizon_s,
            self.radius,
            self.max_speed,
        )
        me = sim.add_agent(_xy(position))
        sim.set_agent_velocity(me, _xy(velocity))
        sim.set_agent_pref_velocity(me, _xy(self._preferred(position, goal_state)))
        for f in neighbours:
            half = f.frame.half if f.frame is not None else np.zeros(3)
            v_j = (f.centers[1] - f.centers[0]) / dt if len(f.centers) > 1 else np.zeros(3)
            p_j = f.centers[0] - v_j * dt  # the forecast starts one period ahead
            j = sim.add_agent(_xy(p_j))
            sim.set_agent_radius(j, float(np.linalg.norm(half[:2]) + d_min / 2))
            sim.set_agent_velocity(j, _xy(v_j))
            sim.set_agent_pref_velocity(j, _xy(v_j))
        for o in self.obstacles:
            sim.add_obstacle([_xy(c) for c in _footprint(o, d_min / 2)])
        if self.obstacles:
            sim.process_obstacles()
        sim.do_step()
        new = sim.get_agent_velocity(me)
        chosen = np.array([new.x, new.y])
        failures: Counter[str] = Counter()
        if np.linalg.norm(chosen - velocity[:2]) > self._reach + _ORCA_TOL:
            failures["orca_unreachable"] += 1
        if _breaks_orca_lines(sim, me, chosen):
            failures["orca_infeasible"] += 1
        target = np.array([*chosen, _ALTITUDE_GAIN * (goal_state[2] - position[2])])
        states, inputs = self._fly(x0, target)
        inflated = InflatedForecasts.from_forecasts(neighbours, theta, alpha, d_min, Mode.DRCVAR, T)
        certificate = certify(states[1:, dyn.position_index], inflated)
        kinds = sorted(k.removeprefix("orca_") for k in failures)
        text = "orca" + (":" + "+".join(kinds) if kinds else "")
        return ControlResult(
            command=inputs[0].copy(),
            states=states,
            inputs=inputs,
            status=SolveStatus.OK,
            solver_status=text,
            solve_time_s=time.perf_counter() - start,
            iterations=0,
            max_violation=max(-certificate.min_slack, 0.0),
            record=SolveRecord(np.concatenate([x0, target]), np.zeros(0), inputs.ravel()),
            certified=certificate.certified,
            failures=dict(failures),
        )

    def _preferred(self, position: FloatArray, goal_state: FloatArray) -> FloatArray:
        """Towards the goal at the speed bound, slowing to arrive: ORCA's preferred velocity."""
        gap = np.asarray(goal_state, float)[:2] - position[:2]
        distance = float(np.linalg.norm(gap))
        if distance < 1e-9:
            return np.zeros(2)
        preferred: FloatArray = gap / distance * min(self.max_speed, distance)
        return preferred

    def _fly(self, x0: FloatArray, target: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The velocity loop towards `target` rolled out over the horizon: states, inputs."""
        T, dyn = self.config.horizon, self.dynamics
        states, inputs = [x0], []
        for _ in range(T):
            u = dyn.velocity_input(states[-1], target, self.floor_z, _TRACKING_GAIN)
            inputs.append(u)
            states.append(np.asarray(self._rollout(states[-1], u)).ravel())
        return np.array(states), np.array(inputs)


def _xy(v: Any) -> tuple[float, float]:
    """The horizontal part of a vector, as RVO2 takes it."""
    return float(v[0]), float(v[1])


def _footprint(obstacle: ObstacleConfig, grow: float) -> FloatArray:
    """The corners of a box's footprint, grown by `grow` [m] on every side, anticlockwise (as
    RVO2 wants an obstacle's vertices), (4, 2)."""
    c, s = np.cos(obstacle.yaw), np.sin(obstacle.yaw)
    a, b = obstacle.size[0] / 2 + grow, obstacle.size[1] / 2 + grow
    local = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    corners: FloatArray = np.asarray(obstacle.center[:2]) + local @ np.array([[c, s], [-s, c]])
    return corners


def _breaks_orca_lines(sim: Any, agent: int, velocity: FloatArray) -> bool:
    """Whether `velocity` lies outside one of the agent's ORCA half-planes (RVO2's line: a
    point and a direction; the allowed side is on the direction's left)."""
    for k in range(sim.get_agent_num_orca_lines(agent)):
        direction, point = (np.asarray(v, float) for v in sim.get_agent_orca_line(agent, k))
        offset = velocity - point
        if direction[0] * offset[1] - direction[1] * offset[0] < -_ORCA_TOL:
            return True
    return False
