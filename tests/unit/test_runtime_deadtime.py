"""Dead-time compensation: how far ahead an agent plans, and its own state there."""

from __future__ import annotations

import numpy as np
import pytest

from riskmpc.dynamics import DoubleIntegrator
from riskmpc.runtime.deadtime import DeadTime

DT = 0.1
DYN = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=5.0)


def _dead_time(fraction=0.5, max_periods=5) -> DeadTime:
    return DeadTime(DYN, DT, fraction, max_periods)


def test_periods_ahead_are_the_typical_dead_time_in_whole_periods_and_never_shrink():
    d = _dead_time()
    assert d.update(latency_s=0.0005, compute_s=0.04) == 0  # 41 ms: within half a period
    for _ in range(20):
        assert d.update(latency_s=0.08, compute_s=0.005) == 2  # 165 ms: acts in period k + 2
    assert d.update(latency_s=0.0005, compute_s=0.01) == 2  # a quick period changes nothing
    assert d.update(latency_s=0.2, compute_s=0.0) == 2  # nor does one slow period (400 ms)
    assert d.largest_s == pytest.approx(0.4)
    for _ in range(20):
        m = d.update(latency_s=2.0, compute_s=0.0)
    assert m == 5  # a lasting 4 s is compensated only up to the cap


def test_without_compensation_the_agent_always_plans_for_the_current_period():
    d = _dead_time(fraction=None)
    assert d.update(latency_s=0.08, compute_s=0.005) == 0
    x = DYN.hover_state(np.array([1.0, 2.0, 3.0]), 0.0)
    np.testing.assert_array_equal(d.predict(x, 7), x)


def test_own_state_is_predicted_under_the_commands_already_sent():
    d = _dead_time()
    d.update(latency_s=0.08, compute_s=0.005)  # m = 2
    a_k, a_k1 = np.array([1.0, 0.0, -0.5]), np.array([-2.0, 1.0, 0.0])
    d.sent(10, a_k)
    d.sent(11, a_k1)
    d.sent(12, np.array([3.0, 3.0, 3.0]))  # acts after the predicted instant: irrelevant
    p0, v0 = np.array([0.0, 1.0, 2.0]), np.array([0.5, -0.5, 0.0])
    x = np.concatenate([p0, v0])
    # Constant acceleration over each period: p += v dt + a dt^2 / 2, v += a dt.
    p1, v1 = p0 + v0 * DT + 0.5 * a_k * DT**2, v0 + a_k * DT
    p2, v2 = p1 + v1 * DT + 0.5 * a_k1 * DT**2, v1 + a_k1 * DT
    np.testing.assert_allclose(d.predict(x, 10), np.concatenate([p2, v2]), atol=1e-12)


def test_a_period_without_its_own_command_holds_the_one_before_or_brakes():
    d = _dead_time()
    x = np.concatenate([np.zeros(3), np.array([1.0, 0.0, 0.0])])
    np.testing.assert_array_equal(d.command_for(5, x), DYN.brake_input(x))
    d.sent(5, np.array([0.3, 0.2, 0.1]))
    np.testing.assert_array_equal(d.command_for(7, x), [0.3, 0.2, 0.1])
