"""A Firefly-like hexacopter: RotorS' parameters, the rotor allocation and the motor lag.

Pure NumPy, so the low-level controller is testable without the physics engine. The MJCF model
(riskmpc.sim.mujoco_model) and the MuJoCo plant (riskmpc.sim.mujoco_plant) are built from
`HexacopterParams`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from riskmpc.solvers.qp import DaqpQP
from riskmpc.types import FloatArray

__all__ = [
    "FIREFLY_HEX",
    "HexacopterParams",
    "LowLevelController",
    "MotorLag",
    "RateLoop",
    "allocation",
]


@dataclass(frozen=True)
class HexacopterParams:
    """Airframe and rotor parameters (ethz-asl/rotors_simulator, firefly.xacro / firefly.yaml).

    Attributes:
        body_mass_kg: Mass of the central body [kg].
        rotor_mass_kg: Mass of each rotor [kg].
        body_inertia_kgm2: Principal moments of the body (I_xx, I_yy, I_zz) [kg m^2], as
            MuJoCo accepts them (see `FIREFLY_HEX` for the change to RotorS' I_zz).
        arm_length_m: Distance of each rotor from the body centre in the xy plane [m].
        rotor_height_m: Height of the rotor plane above the body centre [m].
        rotor_angles_rad: Direction of each arm from the body x axis [rad].
        spin: Turning direction of each rotor, +1 counter-clockwise seen from above.
        thrust_constant: k_f in thrust = k_f omega^2 [N / (rad/s)^2].
        moment_constant_m: c in yaw moment = -spin c thrust [m].
        tau_up_s: Motor time constant while speeding up [s].
        tau_down_s: Motor time constant while slowing down [s].
        max_rotor_speed: Largest rotor speed omega [rad/s].
        rotor_radius_m: Rotor disc radius (collision geometry and disc inertia) [m].
        gravity: g [m/s^2].
    """

    body_mass_kg: float = 1.5
    rotor_mass_kg: float = 0.005
    body_inertia_kgm2: tuple[float, float, float] = (0.0347563, 0.0458929, 0.0806492)
    arm_length_m: float = 0.215
    rotor_height_m: float = 0.037
    rotor_angles_rad: tuple[float, ...] = tuple(
        math.radians(d) for d in (30.0, 90.0, 150.0, -150.0, -90.0, -30.0)
    )
    spin: tuple[int, ...] = (1, -1, 1, -1, 1, -1)
    thrust_constant: float = 8.54858e-6
    moment_constant_m: float = 0.016
    tau_up_s: float = 0.0125
    tau_down_s: float = 0.025
    max_rotor_speed: float = 838.0
    rotor_radius_m: float = 0.1
    gravity: float = 9.81

    def __post_init__(self) -> None:
        ixx, iyy, izz = self.body_inertia_kgm2
        if ixx + iyy < izz or ixx + izz < iyy or iyy + izz < ixx:
            raise ValueError(
                f"body_inertia_kgm2 {self.body_inertia_kgm2} violates the triangle inequality "
                "of a rigid body (I_xx + I_yy >= I_zz and permutations)"
            )
        if len(self.rotor_angles_rad) != len(self.spin):
            raise ValueError("rotor_angles_rad and spin must have one entry per rotor")

    @property
    def n_rotors(self) -> int:
        return len(self.spin)

    @property
    def mass_kg(self) -> float:
        """Total mass: body plus rotors [kg]."""
        return self.body_mass_kg + self.n_rotors * self.rotor_mass_kg

    @property
    def max_rotor_thrust_n(self) -> float:
        """k_f omega_max^2 [N]."""
        return self.thrust_constant * self.max_rotor_speed**2

    def rotor_positions(self) -> FloatArray:
        """Rotor centres in the body frame [m], shape (n_rotors, 3)."""
        a = np.asarray(self.rotor_angles_rad)
        return np.column_stack(
            [
                self.arm_length_m * np.cos(a),
                self.arm_length_m * np.sin(a),
                np.full(a.shape, self.rotor_height_m),
            ]
        )

    def yaw_coefficients(self) -> FloatArray:
        """Yaw moment per newton of each rotor's thrust, -spin c [m], shape (n_rotors,).

        A rotor turning counter-clockwise (spin +1) drags the airframe clockwise, as in RotorS'
        motor model (drag torque = -turning direction * moment constant * thrust).
        """
        return -np.asarray(self.spin, float) * self.moment_constant_m


# RotorS gives I_zz = 0.0977 kg m^2, above I_xx + I_yy = 0.0806492, which no rigid body can have
# (I_zz = ∫(x^2+y^2) dm <= ∫(x^2+z^2) dm + ∫(y^2+z^2) dm = I_xx + I_yy), and MuJoCo rejects it.
# Roll and pitch inertia shape the translation the MPC plans, so they are kept; I_zz is lowered
# to I_xx + I_yy, the flat-body limit a hexacopter nearly reaches (its mass lies near the rotor
# plane). Yaw is the least relevant axis here: the MPC holds the heading.
FIREFLY_HEX = HexacopterParams()


def allocation(params: HexacopterParams) -> FloatArray:
    """The allocation matrix A mapping rotor thrusts f (n_rotors,) [N] to (u1, u2, u3, u4).

    u1 = sum f (collective thrust along body z), (u2, u3) = sum r_k x (0, 0, f_k) restricted to
    x and y, i.e. u2 = sum y_k f_k and u3 = -sum x_k f_k, and u4 = sum -spin_k c f_k.

    Returns:
        A, shape (4, n_rotors).
    """
    r = params.rotor_positions()
    return np.vstack(
        [np.ones(params.n_rotors), r[:, 1], -r[:, 0], params.yaw_coefficients()]
    ).astype(float)


# Priorities when the rotors cannot meet a command (per N of thrust, per N m of moment): roll and
# pitch first, since the attitude carries the translation, then thrust, then yaw (as multirotor
# mixers do). Inside the rotors' limits the command is met exactly and the weights play no part.
_SATURATION_WEIGHTS = np.array([1.0, 10.0, 10.0, 0.1])
# Ridge [per N^2] of the saturated fit: far below every weighted term, it only makes the QP
# strictly convex (A has a null space of dimension n_rotors - 4).
_RIDGE = 1e-9


class LowLevelController:
    """Thrust and body moments (the Quadrotor model's input) -> rotor speed commands.

    Rotor thrusts f solve A f = u (A from `allocation`): the least-norm solution f = A^+ u when
    it lies within [0, k_f omega_max^2]; otherwise the weighted least-squares solution within
    those limits (`_SATURATION_WEIGHTS`), rather than clipping A^+ u rotor by rotor, which would
    turn a saturated climb into a yaw or roll moment nobody asked for. Then omega = sqrt(f / k_f).
    The bounded fit is a 6-variable QP for DAQP, with a tiny ridge that picks one thrust split
    out of the fit's null space (a fifth of the time of SciPy's BVLS; same optimum, tested).
    """

    def __init__(self, params: HexacopterParams = FIREFLY_HEX) -> None:
        self.params = params
        self.matrix = allocation(params)
        self.inverse = np.linalg.pinv(self.matrix)
        self._weighted = _SATURATION_WEIGHTS[:, None] * self.matrix
        n = params.n_rotors
        self._hessian = 2.0 * self._weighted.T @ self._weighted + 2.0 * _RIDGE * np.eye(n)
        self._qp = DaqpQP()

    def rotor_thrusts(self, commands: FloatArray) -> FloatArray:
        """Rotor thrusts [N] of u = (u1..u4); (4,) -> (n_rotors,), (n, 4) -> (n, n_rotors)."""
        u = np.asarray(commands, float)
        top = self.params.max_rotor_thrust_n
        thrusts = np.atleast_2d(u) @ self.inverse.T
        n = self.params.n_rotors
        for i in np.flatnonzero(np.any((thrusts < 0.0) | (thrusts > top), axis=1)):
            g = -2.0 * self._weighted.T @ (_SATURATION_WEIGHTS * np.atleast_2d(u)[i])
            fit = self._qp.solve(
                self._hessian,
                g,
                np.zeros((0, n)),
                np.zeros(0),
                np.zeros(0),
                np.zeros(n),
                np.full(n, top),
            )
            if fit is None:
                raise RuntimeError(f"rotor allocation: DAQP found no thrusts for command {u}")
            thrusts[i] = np.clip(fit, 0.0, top)
        return thrusts[0] if u.ndim == 1 else thrusts

    def rotor_speeds(self, commands: FloatArray) -> FloatArray:
        """Rotor speed commands [rad/s] in [0, max_rotor_speed], same leading shape as commands."""
        speeds = np.sqrt(self.rotor_thrusts(commands) / self.params.thrust_constant)
        return np.minimum(speeds, self.params.max_rotor_speed)


class RateLoop:
    """Body-rate loop that makes the airframe turn as the MPC's model predicts under its command.

    Over each control period a reference omega_ref starts at the measured body rates and
    follows the MPC model's rotational dynamics under the held moments M (paper eq. nonlin):
    I_m omega_ref_dot = M - omega_ref x I_m omega_ref. The moments sent to the allocation are
    M + I_p K (omega_ref - omega), with I_m, I_p the model's and the plant's principal inertia,
    at every plant step. It stands in for the rate controller every real multirotor runs under
    its planner: without it the motor lag alone (12.5 / 25 ms) turns the MPC's bang-bang
    moments into attitude errors that put the crossing on the floor within 2 s (docs/physics.md).

    Args:
        model_inertia: I_m (3,) [kg m^2].
        plant_inertia: I_p (3,) [kg m^2].
        gain: K [1/s] (the choice: `_RATE_GAIN` in riskmpc.sim.mujoco_plant).
        dt: Plant step [s].
    """

    def __init__(
        self,
        model_inertia: FloatArray | Sequence[float],
        plant_inertia: FloatArray | Sequence[float],
        gain: float,
        dt: float,
    ) -> None:
        self._model = np.asarray(model_inertia, float)
        self._plant = np.asarray(plant_inertia, float)
        self.gain, self.dt = gain, dt
        self.reference = np.zeros((0, 3))

    def start(self, rates: FloatArray) -> None:
        """Begin a control period at the measured body rates (n, 3) [rad/s]."""
        self.reference = np.array(rates, dtype=float).reshape(-1, 3)

    def moments(self, commanded: FloatArray, rates: FloatArray) -> FloatArray:
        """Moments (n, 3) [N m] for the held commanded moments (n, 3); advances omega_ref by dt."""
        ref = self.reference
        out = commanded + self._plant * self.gain * (ref - rates)
        accel = (commanded - np.cross(ref, self._model * ref)) / self._model
        self.reference = ref + self.dt * accel
        return out


class MotorLag:
    """First-order rotor speed response with one time constant up and another down.

    d omega / dt = (omega_cmd - omega) / tau, tau = tau_up while omega_cmd > omega, else
    tau_down; integrated exactly over a step with the command held.
    """

    def __init__(self, params: HexacopterParams, dt: float, n: int) -> None:
        self._up = 1.0 - math.exp(-dt / params.tau_up_s)
        self._down = 1.0 - math.exp(-dt / params.tau_down_s)
        self.speeds = np.zeros(n)

    def reset(self, speeds: FloatArray) -> None:
        self.speeds = np.array(speeds, dtype=float)

    def step(self, commanded: FloatArray) -> FloatArray:
        """Advance by dt towards `commanded` [rad/s]; returns the new speeds."""
        gain = np.where(commanded > self.speeds, self._up, self._down)
        self.speeds = self.speeds + gain * (commanded - self.speeds)
        return self.speeds
