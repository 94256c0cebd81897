"""The model's state as nav_msgs/Odometry fields and back; plan stamps; period indices.

nav_msgs/Odometry gives the pose in `header.frame_id` (here the world frame) and the twist in
`child_frame_id` (the robot's body frame). So the linear twist is R^T v for the world-frame
velocity v of the state, and the angular twist is the body rates. A model with an attitude
(the quadrotor: Z-X-Y Euler angles phi, theta, psi with R = Rz(psi) Rx(phi) Ry(theta), body rates
p, q, r) gives R; a point mass (the double integrator) has none, so R = I and its orientation is
the identity. Pure NumPy/SciPy: usable and tested without ROS.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from riskmpc.dynamics import Dynamics, Quadrotor
from riskmpc.sim.mujoco_state import free_joint_state, quadrotor_state
from riskmpc.types import FloatArray

__all__ = [
    "OdometryFields",
    "command_label",
    "odometry_fields",
    "period_of",
    "plan_stamps",
    "state_from_odometry",
]

# A stamp counts as period k once it is within this fraction of a period of t_k = k dt (float
# sums such as 7 * 0.1 = 0.7000000000000001 or 0.6999999999999999 must land on k = 7).
_PERIOD_SLACK = 1e-6


@dataclass(frozen=True)
class OdometryFields:
    """The numbers of one nav_msgs/Odometry: pose in the world frame, twist in the body frame.

    Attributes:
        position: (x, y, z) [m], world frame.
        orientation: Unit quaternion (x, y, z, w), ROS's (and SciPy's) order.
        linear: Body-frame velocity R^T v [m/s].
        angular: Body rates (p, q, r) [rad/s]; zero for a model without attitude.
    """

    # Arrays from `odometry_fields`; the bridges fill them from ROS messages' numbers.
    position: FloatArray | Sequence[float]
    orientation: FloatArray | Sequence[float]
    linear: FloatArray | Sequence[float]
    angular: FloatArray | Sequence[float]


def _has_attitude(dynamics: Dynamics) -> bool:
    """True for the quadrotor's 12-state layout, False for a 6-state point mass."""
    if dynamics.state_names == Quadrotor.state_names:
        return True
    if dynamics.n_x == 6:
        return False
    raise ValueError(
        f"the ROS bridges know the 6-state point mass and the quadrotor layouts, not "
        f"{dynamics.name} ({', '.join(dynamics.state_names)})"
    )


def odometry_fields(state: npt.ArrayLike, dynamics: Dynamics) -> OdometryFields:
    """nav_msgs/Odometry pose and twist of one state x, shape (n_x,)."""
    attitude = _has_attitude(dynamics)
    x = dynamics.validate_state(state)
    velocity = x[dynamics.velocity_index]
    if not attitude:
        identity = np.array([0.0, 0.0, 0.0, 1.0])
        return OdometryFields(x[dynamics.position_index], identity, velocity, np.zeros(3))
    qpos, qvel = free_joint_state(x)
    quat_xyzw = qpos[[4, 5, 6, 3]]
    linear = Rotation.from_quat(quat_xyzw).inv().apply(velocity)
    return OdometryFields(qpos[:3], quat_xyzw, linear, qvel[3:6])


def state_from_odometry(
    fields: OdometryFields, dynamics: Dynamics, previous_yaw: float | None = None
) -> FloatArray:
    """The state x (n_x,) that a nav_msgs/Odometry describes (the inverse of `odometry_fields`).

    Args:
        fields: Pose (world frame) and twist (body frame) of the message.
        dynamics: The robot model, which fixes the state layout.
        previous_yaw: The robot's psi before this message [rad]: psi is unwrapped from it, so it
            stays continuous (the model's psi is unbounded).

    Raises:
        ValueError: A non-finite number, or an orientation that is not a nonzero quaternion.
    """
    values = [fields.position, fields.orientation, fields.linear, fields.angular]
    if not all(np.all(np.isfinite(np.asarray(v, float))) for v in values):
        raise ValueError("odometry must contain only finite numbers")
    quat = np.asarray(fields.orientation, float)
    norm = float(np.linalg.norm(quat))
    if norm < 1e-9:
        raise ValueError("odometry orientation is not a quaternion (norm 0); identity is (0,0,0,1)")
    rotation = Rotation.from_quat(quat / norm)
    velocity = rotation.apply(np.asarray(fields.linear, float))
    position = np.asarray(fields.position, float)
    if not _has_attitude(dynamics):
        return dynamics.validate_state(np.concatenate([position, velocity]))
    quat_wxyz = rotation.as_quat()[[3, 0, 1, 2]]
    qpos = np.concatenate([position, quat_wxyz])
    qvel = np.concatenate([velocity, np.asarray(fields.angular, float)])
    return dynamics.validate_state(quadrotor_state(qpos, qvel, previous_yaw))


def period_of(stamp: float, dt: float) -> int:
    """The control period k whose interval [k dt, (k + 1) dt) holds `stamp` [s].

    Raises:
        ValueError: A stamp before the run's clock starts (k < 0) or not finite.
    """
    if not math.isfinite(stamp):
        raise ValueError(f"stamp must be finite, got {stamp}")
    k = math.floor(stamp / dt + _PERIOD_SLACK)
    if k < 0:
        raise ValueError(f"stamp {stamp} s is before the run's clock starts (period {k})")
    return k


def plan_stamps(stamp: float, dt: float, n: int) -> FloatArray:
    """Times of a plan's rows z(k+l|k), l = 0..n-1: stamp + l dt [s]."""
    return stamp + dt * np.arange(n, dtype=float)


def command_label(dynamics: Dynamics) -> str:
    """The Float64MultiArray layout label that names the command's entries, e.g. "ax,ay,az"."""
    return ",".join(dynamics.input_names)
