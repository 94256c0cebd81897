"""The paper's 12-state nonlinear quadrotor (eq. nonlin, after Sabatino 2015)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import numpy.typing as npt

from riskmpc.dynamics.base import Dynamics, floor_guard
from riskmpc.dynamics.params import FIREFLY, QuadrotorParams
from riskmpc.types import FloatArray

# Brake controller gains (see Quadrotor.brake_input). The velocity loop is kept about ten
# times slower than the attitude loop so the cascade stays stable without tuning per airframe.
_K_VEL_XY = 1.0  # 1/s, horizontal velocity -> desired acceleration
_K_VEL_Z = 2.0  # 1/s, vertical velocity -> desired acceleration
_K_ATT = 64.0  # 1/s^2, attitude error -> angular acceleration (8 rad/s natural frequency)
_K_RATE = 12.8  # 1/s, body-rate damping (damping ratio 0.8)
_K_YAW_RATE = 5.0  # 1/s, yaw-rate damping; the heading itself is held, not steered
_BRAKE_TILT_FRACTION = 0.5  # of max_tilt, leaves attitude authority for the inner loop
_BRAKE_MAX_CLIMB_ACCEL = 0.5  # of g, vertical acceleration limit while braking
_MIN_COS_TILT = 0.5  # floor on cos(phi) cos(theta) in the thrust compensation


class Quadrotor(Dynamics):
    """Rigid-body quadrotor with Z-X-Y Euler angles, thrust and body moments as inputs.

    State (n_x = 12): position x, y, z (m), velocity vx, vy, vz (m/s), Euler angles
    phi (roll), theta (pitch), psi (yaw) (rad), body rates p, q, r (rad/s).
    Input (n_u = 4): collective thrust u_1 (N) and body moments u_2, u_3, u_4 (N m).

    The attitude is R = Rz(psi) Rx(phi) Ry(theta) (scipy `Rotation.from_euler('ZXY',
    [psi, phi, theta])`); the thrust acts along R e_3, and the body rates satisfy
    Rdot = R [omega]_x. Bounds: u_1 in [0, max_thrust], |u_2..4| <= max_moment,
    |phi|, |theta| <= max_tilt, |v_i| <= max_speed, |p|, |q|, |r| <= max_rate;
    position and psi are unbounded.

    Args:
        params: Physical parameters; defaults to the AscTec Firefly-like `FIREFLY`.
    """

    name = "quadrotor"
    state_names = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
    input_names = ("thrust", "moment_x", "moment_y", "moment_z")

    def __init__(self, params: QuadrotorParams = FIREFLY) -> None:
        if not isinstance(params, QuadrotorParams):
            raise ValueError(f"params must be a QuadrotorParams, got {type(params).__name__}")
        self.params = params
        inf = np.inf
        speed, tilt, rate = params.max_speed_mps, params.max_tilt_rad, params.max_rate_radps
        x_ub = np.array([inf, inf, inf, speed, speed, speed, tilt, tilt, inf, rate, rate, rate])
        moment = np.asarray(params.max_moment_nm)
        super().__init__(
            f=_build_f(params),
            x_lb=-x_ub,
            x_ub=x_ub,
            u_lb=np.concatenate([[0.0], -moment]),
            u_ub=np.concatenate([[params.max_thrust_n], moment]),
        )

    def hover_input(self) -> FloatArray:
        """Thrust m g and zero moments, shape (4,)."""
        return np.array([self.params.hover_thrust_n, 0.0, 0.0, 0.0])

    def hover_state(self, position: npt.ArrayLike, yaw: float = 0.0) -> FloatArray:
        """Level state at rest at `position` (3,) m with heading psi = `yaw` rad, shape (12,)."""
        x = np.zeros(self.n_x)
        x[self.position_index] = self.validate_position(position)
        x[8] = float(yaw)
        return x

    def yaw(self, x: npt.ArrayLike) -> float:
        """The yaw angle psi (rad)."""
        return float(self.validate_state(x)[8])

    def yaws(self, states: npt.ArrayLike) -> FloatArray:
        """The yaw angles psi (rad) of states (n, 12), shape (n,), in one array operation."""
        x = np.atleast_2d(np.asarray(states, dtype=float))
        if x.ndim != 2 or x.shape[1] != self.n_x or not np.all(np.isfinite(x)):
            raise ValueError(f"states must be finite, of shape (n, {self.n_x}), got {x.shape}")
        return x[:, 8].copy()

    @property
    def brake_climb_accel(self) -> float:
        """g/2: the braking law's vertical acceleration limit [m/s^2]."""
        return _BRAKE_MAX_CLIMB_ACCEL * self.params.gravity

    @property
    def velocity_loop_accel(self) -> float:
        """g tan(max_tilt / 2): the tilt cap of the velocity loop's horizontal acceleration."""
        return float(self.params.gravity * np.tan(_BRAKE_TILT_FRACTION * self.params.max_tilt_rad))

    def velocity_input(
        self,
        x: npt.ArrayLike,
        velocity: npt.ArrayLike,
        floor_z: float | None = None,
        gain: float | None = None,
    ) -> FloatArray:
        """Cascaded PD towards a world velocity v* that levels the airframe and holds the
        heading (towards rest: the braking law).

        Outer loop: desired acceleration a = -K_v (v - v*) (K_v horizontal: `gain`, default
        1/s), with the horizontal part capped so the
        commanded tilt stays within half of max_tilt and the vertical part within +-g/2; with
        `floor_z`, the vertical part climbs at g/2 wherever a descent could not otherwise be
        stopped above that height (`floor_guard`).
        The desired roll and pitch invert eq. nonlin to first order around hover,
        theta_d = (c psi a_x + s psi a_y) / g and phi_d = (s psi a_x - c psi a_y) / g.
        Inner loop: u_2,3 = I (K_att (angle_d - angle) - K_rate rate) for roll and pitch,
        u_4 = -I_zz K_yaw r, and u_1 = m (g + a_z) / (c phi c theta). The result is
        clipped to the input bounds.

        Args:
            x: Current state, shape (12,).
            velocity: v* [m/s], shape (3,).
            floor_z: The height never to descend through [m], or None.
            gain: K_v of the horizontal loop [1/s]; None: the braking law's.

        Returns:
            Input within [u_lb, u_ub], shape (4,).
        """
        x = self.validate_state(x)
        p = self.params
        g = p.gravity
        k_xy = _K_VEL_XY if gain is None else gain
        error = x[3:6] - np.asarray(velocity, float)
        accel = np.array([-k_xy * error[0], -k_xy * error[1], -_K_VEL_Z * error[2]])
        max_horizontal = self.velocity_loop_accel
        horizontal = np.hypot(accel[0], accel[1])
        if horizontal > max_horizontal:
            accel[:2] *= max_horizontal / horizontal
        climb = self.brake_climb_accel
        accel[2] = np.clip(accel[2], -climb, climb)
        accel[2] = floor_guard(x[2], x[5], accel[2], floor_z, climb)
        phi, theta, psi = x[6:9]
        theta_des = (np.cos(psi) * accel[0] + np.sin(psi) * accel[1]) / g
        phi_des = (np.sin(psi) * accel[0] - np.cos(psi) * accel[1]) / g
        roll_pitch_des = np.clip([phi_des, theta_des], -p.max_tilt_rad, p.max_tilt_rad)
        rates = x[9:12]
        inertia = np.asarray(p.inertia_kgm2)
        moments = np.empty(3)
        moments[:2] = inertia[:2] * (
            _K_ATT * (roll_pitch_des - np.array([phi, theta])) - _K_RATE * rates[:2]
        )
        moments[2] = -inertia[2] * _K_YAW_RATE * rates[2]
        cos_tilt = max(np.cos(phi) * np.cos(theta), _MIN_COS_TILT)
        thrust = p.mass_kg * (g + accel[2]) / cos_tilt
        return np.clip(np.concatenate([[thrust], moments]), self.u_lb, self.u_ub)


def _build_f(params: QuadrotorParams) -> ca.Function:
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    m, g = params.mass_kg, params.gravity
    ixx, iyy, izz = params.inertia_kgm2
    phi, theta, psi = x[6], x[7], x[8]
    p, q, r = x[9], x[10], x[11]
    cphi, sphi = ca.cos(phi), ca.sin(phi)
    ctheta, stheta = ca.cos(theta), ca.sin(theta)
    cpsi, spsi = ca.cos(psi), ca.sin(psi)
    u1 = u[0]
    xdot = ca.vertcat(
        x[3],
        x[4],
        x[5],
        (cpsi * stheta + ctheta * sphi * spsi) * u1 / m,
        (spsi * stheta - ctheta * sphi * cpsi) * u1 / m,
        cphi * ctheta * u1 / m - g,
        p * ctheta + r * stheta,
        p * stheta * sphi / cphi + q - r * ctheta * sphi / cphi,
        -p * stheta / cphi + r * ctheta / cphi,
        (u[1] - (izz - iyy) * q * r) / ixx,
        (u[2] - (ixx - izz) * p * r) / iyy,
        (u[3] - (iyy - ixx) * p * q) / izz,
    )
    return ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])
