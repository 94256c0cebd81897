"""Point-mass double integrator p_ddot = a, the cheap stand-in for the quadrotor."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import numpy.typing as npt

from riskmpc.dynamics.base import Dynamics, floor_guard
from riskmpc.types import FloatArray


class DoubleIntegrator(Dynamics):
    """Point mass commanded in acceleration: p_dot = v, v_dot = a.

    State (n_x = 6): position x, y, z (m), velocity vx, vy, vz (m/s).
    Input (n_u = 3): acceleration ax, ay, az (m/s^2).
    Bounds: |a_i| <= max_accel, |v_i| <= max_speed, position unbounded. With dim=2 the
    state stays 3-D but the az bounds are 0, so a robot starting with vz = 0 keeps its
    altitude.

    Args:
        dim: 3 for free 3-D motion, 2 for motion in the horizontal plane.
        max_accel: Largest absolute acceleration per axis, m/s^2.
        max_speed: Largest absolute velocity per axis, m/s.
        brake_time_s: Time constant tau of the braking input a = -v / tau, s.
    """

    name = "double_integrator"
    state_names = ("x", "y", "z", "vx", "vy", "vz")
    input_names = ("ax", "ay", "az")

    def __init__(
        self,
        dim: int = 3,
        max_accel: float = 2.0,
        max_speed: float = 3.0,
        brake_time_s: float = 0.5,
    ) -> None:
        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        for arg, value in (
            ("max_accel", max_accel),
            ("max_speed", max_speed),
            ("brake_time_s", brake_time_s),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{arg} must be a finite number > 0, got {value!r}")
        self.dim = dim
        self.max_accel = float(max_accel)
        self.max_speed = float(max_speed)
        self.brake_time_s = float(brake_time_s)
        x = ca.SX.sym("x", 6)
        u = ca.SX.sym("u", 3)
        f = ca.Function("f", [x, u], [ca.vertcat(x[3:6], u)], ["x", "u"], ["xdot"])
        x_ub = np.array([np.inf, np.inf, np.inf, max_speed, max_speed, max_speed])
        u_ub = np.array([max_accel, max_accel, max_accel if dim == 3 else 0.0])
        super().__init__(f=f, x_lb=-x_ub, x_ub=x_ub, u_lb=-u_ub, u_ub=u_ub)

    def hover_input(self) -> FloatArray:
        """Zero acceleration, shape (3,)."""
        return np.zeros(self.n_u)

    def hover_state(self, position: npt.ArrayLike, yaw: float = 0.0) -> FloatArray:
        """Motionless state at `position` (3,) m, shape (6,); a point mass has no heading."""
        return np.concatenate([self.validate_position(position), np.zeros(3)])

    def yaw(self, x: npt.ArrayLike) -> float:
        """Always 0: the robot's shape keeps its world-frame orientation."""
        self.validate_state(x)
        return 0.0

    @property
    def brake_climb_accel(self) -> float:
        """The acceleration bound [m/s^2]: the braking law climbs at full thrust."""
        return self.max_accel

    @property
    def velocity_loop_accel(self) -> float:
        """The acceleration bound [m/s^2]."""
        return self.max_accel

    def velocity_input(
        self,
        x: npt.ArrayLike,
        velocity: npt.ArrayLike,
        floor_z: float | None = None,
        gain: float | None = None,
    ) -> FloatArray:
        """a = -(v - v*) / tau (or -gain (v - v*)) clipped to the acceleration bounds, shape
        (3,); with `floor_z`, never a descent through it (`floor_guard`, at the full upward
        bound). Towards v* = 0 it is the braking law (velocity damping)."""
        x = self.validate_state(x)
        error = x[self.velocity_index] - np.asarray(velocity, float)
        rate = -error / self.brake_time_s if gain is None else -gain * error
        a = np.clip(rate, self.u_lb, self.u_ub)
        if self.dim == 3:
            a[2] = floor_guard(x[2], x[5], a[2], floor_z, self.brake_climb_accel)
        return a
