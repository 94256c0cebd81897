"""MuJoCo free-joint state <-> the 12-state layout of `riskmpc.dynamics.Quadrotor`.

MuJoCo's free joint holds qpos = (x, y, z, q_w, q_x, q_y, q_z) and qvel = (v in the world frame,
omega in the body frame). The quadrotor model holds (position, velocity, phi, theta, psi, p, q, r)
with R = Rz(psi) Rx(phi) Ry(theta), i.e. scipy's intrinsic "ZXY" sequence (psi, phi, theta), and
body rates (p, q, r) = omega in the body frame. Pure NumPy/SciPy: usable without MuJoCo.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from riskmpc.types import FloatArray

__all__ = ["free_joint_state", "quadrotor_state"]


def quadrotor_state(
    qpos: npt.ArrayLike, qvel: npt.ArrayLike, previous_yaw: float | None = None
) -> FloatArray:
    """Quadrotor states from free-joint samples.

    Args:
        qpos: Free-joint positions, shape (7,) or (n, 7), quaternion scalar first.
        qvel: Free-joint velocities, shape (6,) or (n, 6).
        previous_yaw: psi [rad] just before the first sample; the yaw sequence is unwrapped
            from it, so psi stays continuous (the model's psi is unbounded) instead of jumping
            by 2 pi at +-pi.

    Returns:
        States, shape (12,) or (n, 12).
    """
    qpos, qvel = np.asarray(qpos, float), np.asarray(qvel, float)
    single = qpos.ndim == 1
    qpos, qvel = np.atleast_2d(qpos), np.atleast_2d(qvel)
    quat_xyzw = qpos[:, [4, 5, 6, 3]]
    psi, phi, theta = Rotation.from_quat(quat_xyzw).as_euler("ZXY").T
    if previous_yaw is not None:
        psi = np.unwrap(np.concatenate([[previous_yaw], psi]))[1:]
    x = np.column_stack([qpos[:, :3], qvel[:, :3], phi, theta, psi, qvel[:, 3:6]])
    return x[0] if single else x


def free_joint_state(x: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Free-joint (qpos (7,), qvel (6,)) of one quadrotor state x (12,)."""
    x = np.asarray(x, float).reshape(12)
    phi, theta, psi = x[6:9]
    quat_xyzw = Rotation.from_euler("ZXY", [psi, phi, theta]).as_quat()
    qpos = np.concatenate([x[:3], quat_xyzw[[3, 0, 1, 2]]])
    qvel = np.concatenate([x[3:6], x[9:12]])
    return qpos, qvel
