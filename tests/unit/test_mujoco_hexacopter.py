"""The Firefly-like hexacopter's low-level controller and motor lag, against independent physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from riskmpc.sim.hexacopter import (
    FIREFLY_HEX,
    HexacopterParams,
    LowLevelController,
    MotorLag,
    RateLoop,
)

K_F = 8.54858e-6  # RotorS firefly.yaml
G = 9.81


def _wrench(thrusts: np.ndarray) -> np.ndarray:
    """(u1, u2, u3, u4) of rotor thrusts from the rotors' geometry, by cross products."""
    total = np.zeros(4)
    for f, angle, spin in zip(thrusts, FIREFLY_HEX.rotor_angles_rad, FIREFLY_HEX.spin, strict=True):
        r = 0.215 * np.array([math.cos(angle), math.sin(angle), 0.0])
        force = np.array([0.0, 0.0, f])
        total[0] += f
        total[1:] += np.cross(r, force)
        # The rotor's drag torque opposes its spin (+1 = counter-clockwise about body z).
        total[3] += -spin * 0.016 * f
    return total


def test_hover_rotor_speed_is_sqrt_m_g_over_6_kf():
    mass = 1.56779  # RotorS' controller mass
    speeds = LowLevelController().rotor_speeds(np.array([mass * G, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(speeds, math.sqrt(mass * G / (6 * K_F)), rtol=1e-12)
    np.testing.assert_allclose(speeds, 547.6, atol=0.05)


def test_allocation_inverts_to_the_commanded_thrust_and_moments():
    controller = LowLevelController()
    rng = np.random.default_rng(0)
    for _ in range(20):
        command = np.array(
            [rng.uniform(8.0, 25.0), *rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.1, 0.1)]
        )
        thrusts = K_F * controller.rotor_speeds(command) ** 2
        np.testing.assert_allclose(_wrench(thrusts), command, atol=1e-9)


def test_allocation_stays_within_the_rotor_limits():
    controller = LowLevelController()
    up = controller.rotor_speeds(np.array([100.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(up, 838.0)
    rolled = controller.rotor_speeds(np.array([1.0, 5.0, 0.0, 0.0]))
    assert rolled.min() >= 0.0 and np.all(rolled <= 838.0)


def test_a_saturated_command_keeps_roll_and_pitch_before_thrust_and_yaw():
    # Near full thrust, a 1 N m pitch moment needs a front rotor above k_f 838^2 = 6.0 N.
    command = np.array([29.43, 0.0, -1.0, 0.3])
    assert (LowLevelController().inverse @ command).max() > K_F * 838.0**2
    speeds = LowLevelController().rotor_speeds(command)
    assert np.all((speeds >= 0.0) & (speeds <= 838.0 + 1e-9))
    got = _wrench(K_F * speeds**2)
    np.testing.assert_allclose(got[1:3], command[1:3], atol=0.02)
    assert got[0] < command[0] and abs(got[3]) < abs(command[3])


def test_a_saturated_allocation_is_the_optimum_scipys_bvls_finds():
    """The bounded weighted fit (DAQP) against SciPy's BVLS on the same problem: the thrusts
    may differ in A's null space, the weighted residual may not."""
    from scipy.optimize import lsq_linear

    from riskmpc.sim.hexacopter import _SATURATION_WEIGHTS

    controller = LowLevelController()
    top = K_F * 838.0**2
    weighted = _SATURATION_WEIGHTS[:, None] * controller.matrix
    rng = np.random.default_rng(7)
    saturated = 0
    for _ in range(300):
        u = np.array([rng.uniform(0.0, 40.0), *rng.normal(0.0, 1.0, 2), rng.normal(0.0, 0.3)])
        if np.all((controller.inverse @ u >= 0.0) & (controller.inverse @ u <= top)):
            continue
        saturated += 1
        ours = controller.rotor_thrusts(u)
        assert np.all((ours >= 0.0) & (ours <= top))
        theirs = lsq_linear(weighted, _SATURATION_WEIGHTS * u, bounds=(0.0, top), method="bvls").x
        residual = [np.sum((weighted @ f - _SATURATION_WEIGHTS * u) ** 2) for f in (ours, theirs)]
        assert residual[0] <= residual[1] + 1e-8
    assert saturated > 100


def test_yaw_torque_sign_matches_the_spin_directions():
    controller = LowLevelController()
    hover = controller.rotor_speeds(np.array([15.0, 0.0, 0.0, 0.0]))
    yaw_left = controller.rotor_speeds(np.array([15.0, 0.0, 0.0, 0.05]))
    spin = np.asarray(FIREFLY_HEX.spin)
    # A positive yaw moment comes from the clockwise rotors (their drag turns the body CCW).
    assert np.all(yaw_left[spin < 0] > hover[spin < 0])
    assert np.all(yaw_left[spin > 0] < hover[spin > 0])
    # The geometry: CCW rotors at 30, 150, -90 deg (RotorS firefly.xacro).
    np.testing.assert_allclose(
        np.degrees(np.asarray(FIREFLY_HEX.rotor_angles_rad))[spin > 0], [30.0, 150.0, -90.0]
    )


@pytest.mark.parametrize("direction", ["up", "down"])
def test_motor_lag_step_response_has_the_configured_time_constants(direction):
    tau = 0.0125 if direction == "up" else 0.025
    n = 50
    lag = MotorLag(FIREFLY_HEX, dt=tau / n, n=1)
    start, target = (100.0, 600.0) if direction == "up" else (600.0, 100.0)
    lag.reset(np.array([start]))
    for _ in range(n):
        lag.step(np.array([target]))
    reached = (lag.speeds[0] - start) / (target - start)
    np.testing.assert_allclose(reached, 1.0 - math.exp(-1.0), rtol=1e-9)  # 63.2 % at t = tau


def test_motor_lag_at_the_plant_step_follows_the_exponential():
    lag = MotorLag(FIREFLY_HEX, dt=1e-3, n=1)
    for _ in range(25):  # 25 ms = 2 tau_up
        lag.step(np.array([800.0]))
    np.testing.assert_allclose(lag.speeds[0], 800.0 * (1.0 - math.exp(-2.0)), rtol=1e-9)


def test_rotorS_inertia_is_rejected_and_the_fix_is_the_flat_body_limit():
    with pytest.raises(ValueError, match="triangle inequality"):
        HexacopterParams(body_inertia_kgm2=(0.0347563, 0.0458929, 0.0977))
    ixx, iyy, izz = FIREFLY_HEX.body_inertia_kgm2
    assert (ixx, iyy) == (0.0347563, 0.0458929)
    assert izz == pytest.approx(ixx + iyy)
    assert FIREFLY_HEX.mass_kg == pytest.approx(1.5 + 6 * 0.005)


def test_rate_loop_reference_follows_the_model_and_feeds_the_command_forward():
    model_inertia = np.array([0.0348, 0.0459, 0.0977])
    loop = RateLoop(model_inertia, np.array([0.03, 0.04, 0.08]), gain=100.0, dt=1e-3)
    loop.start(np.zeros((1, 3)))
    commanded = np.array([[0.1, 0.0, 0.0]])
    for _ in range(100):
        out = loop.moments(commanded, loop.reference.copy())  # the plant turns as the model
        np.testing.assert_allclose(out, commanded)
    # About one axis the model's gyroscopic term vanishes: p(t) = M t / I_xx.
    np.testing.assert_allclose(loop.reference, [[0.1 * 0.1 / 0.0348, 0.0, 0.0]], rtol=1e-12)
    # A plant lagging the reference by 0.1 rad/s gets I_p K 0.1 more moment.
    out = loop.moments(commanded, loop.reference - [0.1, 0.0, 0.0])
    np.testing.assert_allclose(out, [[0.1 + 0.03 * 100.0 * 0.1, 0.0, 0.0]])


def _largest_yaw_moment(thrust: float) -> float:
    """max u4 over rotor thrusts in [0, k_f omega_max^2] giving (thrust, 0, 0, u4): an LP."""
    from scipy.optimize import linprog

    top = K_F * 838.0**2
    columns = np.array([_wrench(np.eye(6)[i] * 1.0) for i in range(6)]).T  # (4, 6) per newton
    fit = linprog(-columns[3], A_eq=columns[:3], b_eq=[thrust, 0.0, 0.0], bounds=[(0.0, top)] * 6)
    assert fit.status == 0
    return -fit.fun


def test_formation6_yaw_moment_bound_is_within_the_hexacopters_authority():
    """The MPC's |u4| bound in formation6 can be delivered at every thrust from m g / 2 to the
    model's largest, 2 m g.

    The default 0.3 N m cannot at high thrust: commanded there, the rotors saturate, the plant
    turns less than the model predicts and the plans fail certification (README, physics).
    """
    from riskmpc.config import load_scenario
    from riskmpc.runner import make_dynamics

    dynamics = make_dynamics(load_scenario("scenarios/formation6.yaml").model)
    bound, max_thrust = dynamics.u_ub[3], dynamics.u_ub[0]
    weight = FIREFLY_HEX.mass_kg * G
    for thrust in np.linspace(0.5 * weight, max_thrust, 25):
        assert _largest_yaw_moment(thrust) >= bound
    assert _largest_yaw_moment(max_thrust) < 0.3
