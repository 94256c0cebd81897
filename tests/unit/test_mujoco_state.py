"""MuJoCo free-joint state <-> the Quadrotor model's 12 states, against scipy and MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from riskmpc.dynamics import Quadrotor
from riskmpc.sim.mujoco_state import free_joint_state, quadrotor_state


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2.0, 2.0, (n, 12))
    x[:, 6:8] = rng.uniform(-1.4, 1.4, (n, 2))  # |phi|, |theta| < pi/2
    x[:, 8] = rng.uniform(-np.pi, np.pi, n)
    return x


def test_round_trip_and_attitude_is_rz_rx_ry():
    for x in _random_states(50):
        qpos, qvel = free_joint_state(x)
        phi, theta, psi = x[6:9]
        quat_xyzw = np.roll(qpos[3:], -1)
        np.testing.assert_allclose(
            Rotation.from_quat(quat_xyzw).as_matrix(), _rz(psi) @ _rx(phi) @ _ry(theta), atol=1e-12
        )
        np.testing.assert_allclose(quadrotor_state(qpos, qvel), x, atol=1e-10)


def test_yaw_is_unwrapped_from_the_previous_sample():
    x = np.zeros(12)
    x[8] = np.pi - 0.01
    after = x.copy()
    after[8] = np.pi + 0.02  # MuJoCo's quaternion only knows -pi + 0.02
    qpos, qvel = free_joint_state(after)
    np.testing.assert_allclose(quadrotor_state(qpos, qvel, previous_yaw=x[8])[8], np.pi + 0.02)


@pytest.mark.mujoco
def test_body_rates_and_euler_rates_agree_with_the_quadrotor_model():
    """Integrate a free body in MuJoCo; the converted angles move as the model's eq. nonlin."""
    import mujoco

    xml = """<mujoco><option timestep="1e-6" gravity="0 0 0"/><worldbody><body><freejoint/>
    <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    f = Quadrotor().f
    for x in _random_states(10, seed=1):
        x[9:12] *= 0.5
        qpos, qvel = free_joint_state(x)
        moved = qpos.copy()
        mujoco.mj_integratePos(model, moved, qvel, 1e-6)
        rate = (quadrotor_state(moved, qvel, previous_yaw=x[8]) - x) / 1e-6
        xdot = np.asarray(f(x, np.zeros(4))).ravel()
        np.testing.assert_allclose(rate[:3], xdot[:3], atol=1e-6)  # world-frame velocity
        np.testing.assert_allclose(rate[6:9], xdot[6:9], rtol=1e-4, atol=1e-4)  # Euler rates
