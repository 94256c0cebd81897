"""Independent checks of the robot models and integrators (analytic solutions, scipy)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from riskmpc.dynamics import (
    FIREFLY,
    DoubleIntegrator,
    Dynamics,
    Plant,
    Quadrotor,
    QuadrotorParams,
    rk4_step,
    simulate_zoh,
)


def _f(model: Dynamics, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.asarray(model.f(x, u)).reshape(-1)


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _random_attitude_state(rng: np.random.Generator) -> np.ndarray:
    x = np.zeros(12)
    x[0:3] = rng.uniform(-5.0, 5.0, 3)
    x[3:6] = rng.uniform(-2.0, 2.0, 3)
    x[6:8] = rng.uniform(-0.5, 0.5, 2)
    x[8] = rng.uniform(-np.pi, np.pi)
    x[9:12] = rng.uniform(-1.0, 1.0, 3)
    return x


def test_hover_is_an_equilibrium_of_the_quadrotor() -> None:
    rng = np.random.default_rng(0)
    quad = Quadrotor()
    for _ in range(20):
        yaw = rng.uniform(-np.pi, np.pi)
        x = quad.hover_state(rng.uniform(-10.0, 10.0, 3), yaw=yaw)
        np.testing.assert_allclose(_f(quad, x, quad.hover_input()), 0.0, atol=1e-12)
        assert quad.yaw(x) == pytest.approx(yaw)
    np.testing.assert_allclose(quad.hover_input(), [1.5 * 9.81, 0.0, 0.0, 0.0])


def test_free_fall_follows_the_parabola() -> None:
    quad = Quadrotor()
    x0 = _random_attitude_state(np.random.default_rng(1))
    states = simulate_zoh(quad, x0, np.zeros(4), duration=1.0, dt=1e-3)
    t = np.arange(1001)[:, None] * 1e-3
    gravity = np.array([0.0, 0.0, -9.81])
    np.testing.assert_allclose(
        states[:, 0:3], x0[0:3] + x0[3:6] * t + 0.5 * gravity * t**2, atol=1e-10
    )
    np.testing.assert_allclose(states[:, 3:6], x0[3:6] + gravity * t, atol=1e-10)


def test_constant_yaw_rate_integrates_to_a_linear_heading() -> None:
    quad = Quadrotor()
    yaw_rate, yaw0 = 1.3, 0.4
    x0 = quad.hover_state([1.0, -2.0, 3.0], yaw=yaw0)
    x0[11] = yaw_rate
    states = simulate_zoh(quad, x0, quad.hover_input(), duration=1.0, dt=1e-3)
    t = np.arange(1001) * 1e-3
    np.testing.assert_allclose(states[:, 8], yaw0 + yaw_rate * t, atol=1e-12)
    others = [i for i in range(12) if i != 8]
    np.testing.assert_allclose(states[:, others], np.tile(x0[others], (1001, 1)), atol=1e-12)


def test_thrust_direction_matches_scipy_zxy_rotation() -> None:
    rng = np.random.default_rng(2)
    quad = Quadrotor()
    for _ in range(20):
        x = _random_attitude_state(rng)
        u = np.array([rng.uniform(0.0, 29.0), *rng.uniform(-1.0, 1.0, 3)])
        phi, theta, psi = x[6:9]
        rotation = Rotation.from_euler("ZXY", [psi, phi, theta]).as_matrix()
        expected = rotation[:, 2] * u[0] / FIREFLY.mass_kg + np.array([0.0, 0.0, -9.81])
        np.testing.assert_allclose(_f(quad, x, u)[3:6], expected, atol=1e-12)


def test_euler_rates_agree_with_rotation_matrix_kinematics() -> None:
    rng = np.random.default_rng(3)
    quad = Quadrotor()
    amplitude = rng.uniform(0.2, 0.8, 3)
    frequency = rng.uniform(1.0, 4.0, 3)
    phase = rng.uniform(0.0, 2 * np.pi, 3)

    def omega(t: float) -> np.ndarray:
        return amplitude * np.sin(frequency * t + phase)

    def euler_rhs(t: float, angles: np.ndarray) -> np.ndarray:
        x = np.zeros(12)
        x[6:9] = angles
        x[9:12] = omega(t)
        return _f(quad, x, np.zeros(4))[6:9]

    def matrix_rhs(t: float, flat: np.ndarray) -> np.ndarray:
        rotation = flat.reshape(3, 3)
        return (rotation @ _hat(omega(t))).reshape(-1)

    angles0 = np.array([0.1, -0.2, 0.7])
    r0 = Rotation.from_euler("ZXY", [angles0[2], angles0[0], angles0[1]]).as_matrix()
    tol = {"rtol": 1e-11, "atol": 1e-12, "method": "DOP853"}
    angles = solve_ivp(euler_rhs, (0.0, 0.5), angles0, **tol).y[:, -1]
    matrix = solve_ivp(matrix_rhs, (0.0, 0.5), r0.reshape(-1), **tol).y[:, -1].reshape(3, 3)
    from_angles = Rotation.from_euler("ZXY", [angles[2], angles[0], angles[1]]).as_matrix()
    assert np.abs(angles - angles0).max() > 0.05  # the attitude really moved
    np.testing.assert_allclose(from_angles, matrix, atol=1e-8)


def test_body_rate_dynamics_match_vector_euler_equation() -> None:
    rng = np.random.default_rng(4)
    params = dataclasses.replace(FIREFLY, inertia_kgm2=(0.02, 0.05, 0.09))
    quad = Quadrotor(params)
    inertia = np.diag(params.inertia_kgm2)
    for _ in range(20):
        x = _random_attitude_state(rng)
        x[9:12] = rng.uniform(-3.0, 3.0, 3)
        u = np.array([10.0, *rng.uniform(-1.0, 1.0, 3)])
        w = x[9:12]
        expected = np.linalg.solve(inertia, u[1:] - np.cross(w, inertia @ w))
        np.testing.assert_allclose(_f(quad, x, u)[9:12], expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("as_function", [False, True])
def test_rk4_is_exact_for_the_double_integrator(as_function: bool) -> None:
    rng = np.random.default_rng(5)
    model = DoubleIntegrator()
    dt = 0.1
    step = rk4_step(model.f if as_function else model, dt)
    for _ in range(5):
        x, u = rng.normal(size=6), rng.normal(size=3)
        expected = np.concatenate([x[:3] + x[3:] * dt + 0.5 * u * dt**2, x[3:] + u * dt])
        np.testing.assert_allclose(np.asarray(step(x, u)).reshape(-1), expected, atol=1e-14)


def _quadrotor_reference(quad: Quadrotor, x0: np.ndarray, u: np.ndarray, t: np.ndarray):
    return solve_ivp(
        lambda _t, x: _f(quad, x, u),
        (0.0, t[-1]),
        x0,
        t_eval=t,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    ).y.T


def test_simulate_zoh_matches_scipy_on_the_quadrotor() -> None:
    quad = Quadrotor()
    x0 = _random_attitude_state(np.random.default_rng(6))
    u = np.array([1.1 * FIREFLY.hover_thrust_n, 0.05, -0.03, 0.02])
    states = simulate_zoh(quad, x0, u, duration=0.5, dt=1e-3)
    reference = _quadrotor_reference(quad, x0, u, np.arange(501) * 1e-3)
    assert np.abs(states[-1] - x0).max() > 0.1  # non-trivial motion
    np.testing.assert_allclose(states, reference, rtol=1e-9, atol=1e-9)


def test_rk4_substeps_match_scipy_on_the_quadrotor() -> None:
    quad = Quadrotor()
    x0 = _random_attitude_state(np.random.default_rng(7))
    u = np.array([0.9 * FIREFLY.hover_thrust_n, -0.04, 0.06, -0.01])
    x1 = np.asarray(rk4_step(quad, 0.1, n_substeps=20)(x0, u)).reshape(-1)
    reference = _quadrotor_reference(quad, x0, u, np.array([0.0, 0.1]))[-1]
    np.testing.assert_allclose(x1, reference, rtol=1e-9, atol=1e-9)


def test_output_shapes_and_function_signature() -> None:
    for model, n_x, n_u in ((Quadrotor(), 12, 4), (DoubleIntegrator(), 6, 3)):
        assert (model.n_x, model.n_u) == (n_x, n_u)
        assert len(model.state_names) == n_x and len(model.input_names) == n_u
        assert model.f.name() == "f" and model.f.name_in() == ["x", "u"]
        x0 = model.hover_state([1.0, 2.0, 3.0])
        assert x0.shape == (n_x,) and model.hover_input().shape == (n_u,)
        np.testing.assert_allclose(x0[model.position_index], [1.0, 2.0, 3.0])
        np.testing.assert_allclose(x0[model.velocity_index], 0.0)
        assert model.brake_input(x0).shape == (n_u,)
        assert rk4_step(model, 0.1)(x0, model.hover_input()).shape == (n_x, 1)
        states = simulate_zoh(model, x0, model.hover_input())
        assert states.shape == (101, n_x) and states.dtype == np.float64
        np.testing.assert_array_equal(states[0], x0)
        assert Plant(model, duration=0.05, dt=1e-2).simulate(x0, model.hover_input()).shape == (
            6,
            n_x,
        )


def test_bounds_are_consistent_with_hover() -> None:
    for model in (Quadrotor(), DoubleIntegrator(), DoubleIntegrator(dim=2)):
        x = model.hover_state([3.0, -4.0, 5.0], yaw=0.3)
        assert np.all(model.x_lb <= x) and np.all(x <= model.x_ub)
        u = model.hover_input()
        assert np.all(model.u_lb <= u) and np.all(u <= model.u_ub)
        with pytest.raises(ValueError):
            model.x_lb[0] = 0.0  # read-only
    quad = Quadrotor()
    np.testing.assert_allclose(quad.u_lb, [0.0, -1.0, -1.0, -0.3])
    np.testing.assert_allclose(quad.u_ub, [2 * 1.5 * 9.81, 1.0, 1.0, 0.3])
    inf = np.inf
    np.testing.assert_array_equal(
        quad.x_ub, [inf, inf, inf, 3.0, 3.0, 3.0, 0.5, 0.5, inf, 3.0, 3.0, 3.0]
    )
    np.testing.assert_array_equal(quad.x_lb, -quad.x_ub)
    np.testing.assert_array_equal(DoubleIntegrator(dim=2).u_ub, [2.0, 2.0, 0.0])


def test_double_integrator_brake_is_clipped_velocity_damping() -> None:
    model = DoubleIntegrator(max_accel=2.0)
    np.testing.assert_allclose(model.brake_input([0, 0, 0, 0.5, -0.2, 0.1]), [-1.0, 0.4, -0.2])
    np.testing.assert_allclose(model.brake_input([0, 0, 0, 3.0, -2.0, 0.9]), [-2.0, 2.0, -1.8])
    np.testing.assert_allclose(DoubleIntegrator(dim=2).brake_input([0, 0, 0, 0, 0, 1.0]), 0.0)
    assert model.yaw([1, 2, 3, 4, 5, 6]) == 0.0


def test_quadrotor_brake_stops_and_levels_the_vehicle() -> None:
    quad = Quadrotor()
    x = np.array([0.0, 0.0, 5.0, 2.5, -1.5, 0.8, 0.2, -0.15, 0.4, 0.5, -0.3, 0.8])
    max_tilt = 0.0
    for _ in range(800):  # 8 s, brake recomputed every 10 ms
        u = quad.brake_input(x)
        assert np.all(quad.u_lb <= u) and np.all(u <= quad.u_ub)
        states = simulate_zoh(quad, x, u, duration=0.01, dt=1e-3)
        max_tilt = max(max_tilt, np.abs(states[:, 6:8]).max())
        x = states[-1]
    np.testing.assert_allclose(x[3:6], 0.0, atol=1e-2)
    np.testing.assert_allclose(x[6:8], 0.0, atol=1e-3)
    np.testing.assert_allclose(x[9:12], 0.0, atol=1e-2)
    assert max_tilt <= FIREFLY.max_tilt_rad
    assert abs(x[2] - 5.0) < 2.0  # it did not fall out of the sky


def test_bad_arguments_raise_value_error() -> None:
    quad = Quadrotor()
    x0, u = quad.hover_state([0.0, 0.0, 1.0]), quad.hover_input()
    with pytest.raises(ValueError, match="duration"):
        simulate_zoh(quad, x0, u, duration=0.1005, dt=1e-3)
    with pytest.raises(ValueError, match="dt"):
        simulate_zoh(quad, x0, u, dt=0.0)
    with pytest.raises(ValueError, match="x must have 12"):
        simulate_zoh(quad, x0[:6], u)
    with pytest.raises(ValueError, match="u must be finite"):
        simulate_zoh(quad, x0, [np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="n_substeps"):
        rk4_step(quad, 0.1, n_substeps=0)
    with pytest.raises(ValueError, match="dim"):
        DoubleIntegrator(dim=1)
    with pytest.raises(ValueError, match="mass_kg"):
        dataclasses.replace(FIREFLY, mass_kg=-1.0)
    with pytest.raises(ValueError, match="max_thrust_n"):
        dataclasses.replace(FIREFLY, max_thrust_n=10.0)
    with pytest.raises(ValueError, match="max_tilt_rad"):
        dataclasses.replace(FIREFLY, max_tilt_rad=2.0)
    with pytest.raises(ValueError, match="inertia_kgm2"):
        QuadrotorParams(1.0, (0.1, 0.1), 9.81, 30.0, (1.0, 1.0, 1.0), 0.5, 3.0, 3.0)


@pytest.mark.parametrize("model", ["quadrotor", "double_integrator"])
def test_yaws_of_a_trajectory_are_the_yaw_of_each_state(model):
    from riskmpc.config import ModelConfig
    from riskmpc.runner import make_dynamics

    dyn = make_dynamics(ModelConfig(kind=model))
    states = np.random.default_rng(3).normal(size=(50, dyn.n_x))
    np.testing.assert_array_equal(dyn.yaws(states), [dyn.yaw(x) for x in states])
    bad = states.copy()
    bad[7, 0] = np.nan
    with pytest.raises(ValueError):
        dyn.yaws(bad)
