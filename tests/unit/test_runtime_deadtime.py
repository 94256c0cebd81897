"""Dead-time compensation: how far ahead an agent plans, and its own state there."""

from __future__ import annotations

import numpy as np
import pytest

from riskmpc.dynamics import DoubleIntegrator
from riskmpc.runtime.deadtime import DeadTime
from riskmpc.wire.messages import Command

DT = 0.1
DYN = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=5.0)


def _command(period: int, inputs, states=(), gains=()) -> Command:
    rows = tuple(tuple(map(float, r)) for r in np.atleast_2d(inputs))
    return Command("a1", period, period * DT, 0, rows[0], rows, states, gains)


def _dead_time(fraction=0.5, max_periods=5) -> DeadTime:
    return DeadTime(DYN, DT, fraction, max_periods)


def test_periods_ahead_are_the_typical_dead_time_in_whole_periods():
    d = _dead_time()
    assert d.plan_for(0, latency_s=0.0005, compute_s=0.04) == 0  # 41 ms: within half a period
    for k in range(1, 9):  # the first ten periods are only measured
        assert d.plan_for(k, latency_s=0.08, compute_s=0.005) == k
    for k in range(9, 21):
        assert d.plan_for(k, latency_s=0.08, compute_s=0.005) == k + 2  # 165 ms: period k + 2
    assert d.periods == 2
    assert d.plan_for(21, latency_s=0.2, compute_s=0.0) == 23  # one slow period (400 ms): no
    assert d.largest_s == pytest.approx(0.4)
    for k in range(22, 42):
        target = d.plan_for(k, latency_s=2.0, compute_s=0.0)
    assert target == 41 + 5  # a lasting 4 s is compensated only up to the cap
    assert d.largest_periods == 5


def test_planned_periods_only_move_forward_and_m_shrinks_when_periods_are_skipped():
    d = _dead_time()
    for k in range(20):
        d.plan_for(k, latency_s=0.08, compute_s=0.005)  # m = 2
    planned = [d.plan_for(k, latency_s=0.0005, compute_s=0.005) for k in range(20, 40)]
    assert all(b > a for a, b in zip(planned, planned[1:], strict=False))
    assert planned[-1] == 39 + 2  # stepping every period, m cannot shrink: k + m would repeat
    assert d.plan_for(45, latency_s=0.0005, compute_s=0.005) == 45  # five periods skipped: m = 0
    assert d.periods == 0 and d.largest_periods == 2


def test_without_compensation_the_agent_always_plans_for_the_current_period():
    d = _dead_time(fraction=None)
    assert d.plan_for(7, latency_s=0.08, compute_s=0.005) == 7
    assert d.periods == d.largest_periods == 0  # what the run reports
    x = DYN.hover_state(np.array([1.0, 2.0, 3.0]), 0.0)
    np.testing.assert_array_equal(d.predict(x, 7, d.periods), x)


def test_own_state_is_predicted_under_the_commands_already_sent():
    d = _dead_time()
    for k in range(10):
        d.plan_for(k, latency_s=0.08, compute_s=0.005)
    assert d.plan_for(10, latency_s=0.08, compute_s=0.005) == 12  # m = 2
    a_k, a_k1 = np.array([1.0, 0.0, -0.5]), np.array([-2.0, 1.0, 0.0])
    d.sent(_command(10, np.vstack([a_k, np.full(3, 2.5)])))  # row 1 overtaken by the next
    d.sent(_command(11, a_k1))
    d.sent(_command(12, np.array([3.0, 3.0, 3.0])))  # acts after the predicted instant
    p0, v0 = np.array([0.0, 1.0, 2.0]), np.array([0.5, -0.5, 0.0])
    x = np.concatenate([p0, v0])
    # Constant acceleration over each period: p += v dt + a dt^2 / 2, v += a dt.
    p1, v1 = p0 + v0 * DT + 0.5 * a_k * DT**2, v0 + a_k * DT
    p2, v2 = p1 + v1 * DT + 0.5 * a_k1 * DT**2, v1 + a_k1 * DT
    np.testing.assert_allclose(d.predict(x, 10, 2), np.concatenate([p2, v2]), atol=1e-12)


def test_a_period_without_its_own_command_plays_the_one_before_on_or_brakes():
    d = _dead_time()
    x = np.concatenate([np.zeros(3), np.array([1.0, 0.0, 0.0])])
    np.testing.assert_array_equal(d.command_for(5, x), DYN.brake_input(x))
    plan = np.array([[0.3, 0.2, 0.1], [0.0, 0.1, 0.2], [-0.1, 0.0, 0.0]])
    d.sent(_command(5, plan))
    np.testing.assert_array_equal(d.command_for(6, x), plan[1])  # as the world plays it on
    np.testing.assert_array_equal(d.command_for(9, x), plan[2])  # past its end: the last row


def test_a_played_on_command_feeds_back_and_stays_within_the_input_bounds():
    d = _dead_time()
    K = np.hstack([-np.eye(3), -2.0 * np.eye(3)])  # (n_u, n_x): a = -(p - p_l) - 2 (v - v_l)
    states = ((0.0,) * 6, (0.1, 0.0, 0.0, 1.0, 0.0, 0.0))
    gains = (tuple(K.ravel()), tuple(K.ravel()))
    d.sent(_command(3, [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]], states, gains))
    x = np.array([0.3, 0.0, 0.0, 1.0, 0.0, -0.5])
    # a = 0.5 - (0.3 - 0.1) - 2 (1.0 - 1.0) = 0.3 in x; -2 (-0.5) = 1.0 in z.
    np.testing.assert_allclose(d.command_for(4, x), [0.3, 0.0, 1.0])
    far = np.array([-9.0, 0.0, 0.0, 1.0, 0.0, 0.0])  # a_x = 0.5 + 9.1: beyond the 3 m/s^2 bound
    np.testing.assert_allclose(d.command_for(4, far), [3.0, 0.0, 0.0])


def test_a_braking_command_is_the_braking_law_at_the_state_it_meets():
    d = _dead_time()
    rows = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    d.sent(Command("a1", 2, 0.2, 0, rows[0], rows, brake=True))
    for v in ([1.0, 0.0, 0.0], [0.0, -2.0, 0.5]):
        x = np.concatenate([np.zeros(3), v])
        np.testing.assert_array_equal(d.command_for(3, x), DYN.brake_input(x))
        assert np.any(DYN.brake_input(x) != 0.0)  # not the rows it carries


def test_the_dead_time_is_both_delays_plus_the_compute_time():
    d = _dead_time()
    for k in range(12):  # 2 x 10 ms + 200 ms = 220 ms: period k + 3
        target = d.plan_for(k, latency_s=0.01, compute_s=0.2)
    assert target == 11 + 3 and d.largest_s == pytest.approx(0.22)


def test_a_played_command_below_its_lower_bound_is_clipped_to_it():
    from riskmpc.runtime.deadtime import played_input

    command = _command(2, [[-9.0, 0.5, -3.5]])
    np.testing.assert_allclose(played_input(DYN, command, 2, np.zeros(6)), [-3.0, 0.5, -3.0])


def test_the_own_state_is_predicted_with_the_plans_feedback():
    """A command with gains: the prediction plays inputs_l + K_l (x - states_l) at the state it
    reaches, as the world does, not the feedforward alone."""
    from riskmpc.dynamics import rk4_step

    d = _dead_time()
    K = np.hstack([-np.eye(3), -2.0 * np.eye(3)])
    states = ((0.0,) * 6, (0.1, 0.0, 0.0, 1.0, 0.0, 0.0))
    d.sent(_command(3, [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]], states, (tuple(K.ravel()),) * 2))
    x0 = np.array([0.3, 0.2, 0.0, 1.0, 0.0, -0.5])
    step, x = rk4_step(DYN, DT), x0
    for row in (0, 1):
        u = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]][row]) + K @ (x - np.array(states[row]))
        x = np.asarray(step(x, np.clip(u, DYN.u_lb, DYN.u_ub))).ravel()
    np.testing.assert_allclose(d.predict(x0, 3, 2), x, atol=1e-12)


def test_commands_for_every_period_the_prediction_crosses_are_kept():
    """Four periods ahead: the commands sent for the next four periods are all still there
    when the next prediction plays them, one per period."""
    from riskmpc.dynamics import rk4_step

    d = _dead_time()
    for k in range(10):
        d.plan_for(k, latency_s=0.2, compute_s=0.0)  # 400 ms: four periods ahead
    assert d.periods == 4
    accels = {j: [0.1 * (j - 9), 0.0, -0.2] for j in range(10, 15)}
    for j, a in accels.items():
        d.sent(_command(j, [a]))
    x0 = np.array([0.0, 0.0, 1.0, 0.5, 0.0, 0.0])
    step, x = rk4_step(DYN, DT), x0
    for j in range(11, 15):
        x = np.asarray(step(x, np.array(accels[j]))).ravel()
    np.testing.assert_allclose(d.predict(x0, 11, 4), x, atol=1e-12)
