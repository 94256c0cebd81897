"""The ROS 1 bridge's conversions (no ROS needed): odometry fields, periods, plan stamps.

The quaternion and rotation references are written out by hand from the model's convention
(R = Rz(psi) Rx(phi) Ry(theta)), independently of the SciPy calls the bridge makes.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from riskmpc.dynamics import DoubleIntegrator, Quadrotor
from riskmpc.wire.odometry import (
    OdometryFields,
    command_label,
    odometry_fields,
    period_of,
    plan_stamps,
    state_from_odometry,
)


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product a b of quaternions (x, y, z, w)."""
    (ax, ay, az, aw), (bx, by, bz, bw) = a, b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _axis_quaternion(axis: int, angle: float) -> np.ndarray:
    q = np.zeros(4)
    q[axis], q[3] = math.sin(angle / 2), math.cos(angle / 2)
    return q


def _matrix(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def _same_attitude(q: np.ndarray, expected: np.ndarray) -> None:
    sign = 1.0 if q @ expected >= 0 else -1.0
    np.testing.assert_allclose(sign * q, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_quadrotor_odometry_is_the_pose_in_the_world_and_the_twist_in_the_body(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, 12)
    x[:3] *= 10
    phi, theta, psi = x[6], x[7], 3.0 * x[8]
    x[8] = psi
    f = odometry_fields(x, Quadrotor())
    q = _hamilton(
        _hamilton(_axis_quaternion(2, psi), _axis_quaternion(0, phi)), _axis_quaternion(1, theta)
    )
    rotation = _matrix(2, psi) @ _matrix(0, phi) @ _matrix(1, theta)
    np.testing.assert_allclose(f.position, x[:3], rtol=0, atol=0)
    _same_attitude(f.orientation, q)
    np.testing.assert_allclose(f.linear, rotation.T @ x[3:6], rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.angular, x[9:12], rtol=0, atol=0)


def test_point_mass_odometry_has_the_identity_attitude_and_the_world_velocity():
    x = np.array([1.0, -2.0, 3.0, 0.5, -0.25, 0.125])
    f = odometry_fields(x, DoubleIntegrator())
    np.testing.assert_array_equal(f.orientation, [0, 0, 0, 1])
    np.testing.assert_array_equal(f.position, x[:3])
    np.testing.assert_array_equal(f.linear, x[3:6])
    np.testing.assert_array_equal(f.angular, np.zeros(3))


@pytest.mark.parametrize("seed", range(5))
def test_state_from_odometry_inverts_the_conversion(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, 12)
    x[8] *= 3.0  # |phi|, |theta| < 1 rad keep the Z-X-Y angles unique
    back = state_from_odometry(odometry_fields(x, Quadrotor()), Quadrotor(), previous_yaw=x[8])
    np.testing.assert_allclose(back, x, rtol=0, atol=1e-12)


def test_yaw_stays_continuous_across_pi():
    x = np.zeros(12)
    x[8] = math.pi + 0.2  # a quaternion alone gives -pi + 0.2
    f = odometry_fields(x, Quadrotor())
    assert state_from_odometry(f, Quadrotor(), previous_yaw=math.pi - 0.1)[8] == pytest.approx(
        math.pi + 0.2, abs=1e-12
    )
    assert state_from_odometry(f, Quadrotor())[8] == pytest.approx(-math.pi + 0.2, abs=1e-12)


def test_point_mass_body_velocity_is_turned_into_the_world_frame():
    yaw = math.pi / 2
    fields = OdometryFields([1, 2, 3], _axis_quaternion(2, yaw) * 3.0, [1, 0, 0], [0, 0, 0])
    x = state_from_odometry(fields, DoubleIntegrator())  # the quaternion is normalised
    np.testing.assert_allclose(x, [1, 2, 3, 0, 1, 0], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("orientation", "position", "text"),
    [
        ([0, 0, 0, 0], [0, 0, 0], "norm 0"),
        ([0, 0, 0, 1], [0, float("nan"), 0], "finite"),
        ([0, 0, float("inf"), 1], [0, 0, 0], "finite"),
    ],
)
def test_bad_odometry_is_rejected(orientation, position, text):
    fields = OdometryFields(position, orientation, [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match=text):
        state_from_odometry(fields, Quadrotor())


def test_a_model_of_another_layout_is_refused():
    model = SimpleNamespace(
        state_names=tuple("abcdefgh"), n_x=8, name="other", validate_state=np.asarray
    )
    with pytest.raises(ValueError, match="other"):
        odometry_fields(np.zeros(8), model)


@pytest.mark.parametrize(
    ("stamp", "k"),
    [(0.0, 0), (0.05, 0), (0.7, 7), (0.6999999999999999, 7), (7 * 0.1, 7), (0.7999, 7)],
)
def test_a_stamp_falls_in_the_period_that_holds_it(stamp, k):
    assert period_of(stamp, 0.1) == k


def test_wall_clock_stamps_give_periods_and_times_before_zero_do_not():
    assert period_of(1_765_800_000.25, 0.1) == 17_658_000_002
    for stamp, says in ((-0.05, "before the run's clock starts"), (float("nan"), "finite")):
        with pytest.raises(ValueError, match=says):
            period_of(stamp, 0.1)
    with pytest.raises(ValueError, match="stamp must be finite, got inf"):
        period_of(float("inf"), 0.1)


def test_plan_rows_are_stamped_one_period_apart():
    np.testing.assert_allclose(plan_stamps(2.0, 0.1, 4), [2.0, 2.1, 2.2, 2.3], rtol=0, atol=1e-15)


def test_command_label_names_the_inputs_in_order():
    assert command_label(Quadrotor()) == "thrust,moment_x,moment_y,moment_z"
    assert command_label(DoubleIntegrator()) == "ax,ay,az"
