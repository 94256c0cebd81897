"""The calibrated radius: its update, the instances it counts, and the rate it converges to."""

from __future__ import annotations

import numpy as np
import pytest

from riskmpc.calibrated import CalibratedRadius
from riskmpc.config import load_scenario
from riskmpc.constraints import NeighbourForecast
from riskmpc.control.certificate import InflatedForecasts
from riskmpc.types import Mode

SIZE = np.ones(3)  # the neighbour's 1 m cube


def _forecast(centers: np.ndarray) -> NeighbourForecast:
    T = len(centers)
    return NeighbourForecast.of_box(centers, SIZE, 0.0, np.zeros((T, 1, 3)), np.ones((T, 1)))


def _radius(T=2, theta=0.01, alpha=0.1, step=0.01, top=0.05, band=0.5) -> CalibratedRadius:
    return CalibratedRadius(T, theta, alpha, 0.3, step, top, band)


def test_a_violation_raises_its_step_and_a_clear_instance_lowers_it():
    """A plan 0.2 m from where the neighbour then is (under d_min = 0.3: a violation) raises
    theta_l by gamma (1 - alpha); one 0.4 m away, predicted within the band, lowers it by
    gamma alpha; one predicted beyond the band does not count."""
    radius = _radius()
    # Plan at k = 0: the robot at x = 0.7 (l = 1) and 0.9 (l = 2); predicted neighbour at x = 0.
    planned = np.array([[0.0, 0, 0], [0.7, 0, 0], [0.9, 0, 0]])
    radius.record(0, planned, {"b": _forecast(np.zeros((2, 3)))})
    # The cube's face is at x = 0.5: 0.2 m and 0.4 m from the plans, predicted slack -0.1, 0.1.
    radius.update(1, {"b": (np.zeros(3), 0.0, SIZE)})
    np.testing.assert_allclose(radius.theta, [0.01 + 0.01 * 0.9, 0.01])
    radius.update(2, {"b": (np.zeros(3), 0.0, SIZE)})
    np.testing.assert_allclose(radius.theta, [0.019, 0.01 - 0.01 * 0.1])
    assert list(radius.violations) == [1, 0] and list(radius.instances) == [1, 1]
    far = _radius()
    far.record(0, planned + [3.0, 0, 0], {"b": _forecast(np.zeros((2, 3)))})  # slack > band
    far.update(1, {"b": (np.array([3.5, 0, 0]), 0.0, SIZE)})
    np.testing.assert_array_equal(far.theta, [0.01, 0.01])
    assert far.instances.sum() == 0


def test_theta_stays_within_zero_and_its_cap():
    radius = _radius(T=1, theta=0.0, step=0.1, top=0.05)
    for k in range(5):
        radius.record(k, np.array([[0.0, 0, 0], [0.6, 0, 0]]), {"b": _forecast(np.zeros((1, 3)))})
        radius.update(k + 1, {"b": (np.zeros(3), 0.0, SIZE)})
    assert radius.theta[0] == pytest.approx(0.05)
    low = _radius(T=1, theta=0.001, step=0.1)
    low.record(0, np.array([[0.0, 0, 0], [0.95, 0, 0]]), {"b": _forecast(np.zeros((1, 3)))})
    low.update(1, {"b": (np.zeros(3), 0.0, SIZE)})
    assert low.theta[0] == 0.0


@pytest.mark.parametrize("alpha", [0.05, 0.2])
def test_the_violation_rate_tracks_alpha_where_a_larger_theta_keeps_further_away(alpha):
    """A synthetic world in which the plan keeps d_min + theta / alpha + e from where the
    neighbour will be, with e ~ N(0, 0.1 m): whatever the noise, the long-run share of
    violations comes to alpha (adaptive conformal inference), from a start far off."""
    rng = np.random.default_rng(3)
    radius = _radius(T=1, theta=0.0, alpha=alpha, step=0.002, top=1.0, band=10.0)
    for k in range(6000):
        gap = 0.3 + radius.theta[0] / alpha + rng.normal(0.0, 0.1)
        planned = np.array([[0.0, 0, 0], [0.5 + gap, 0, 0]])  # the cube's face at x = 0.5
        radius.record(k, planned, {"b": _forecast(np.zeros((1, 3)))})
        radius.update(k + 1, {"b": (np.zeros(3), 0.0, SIZE)})
    rate = radius.violations[0] / radius.instances[0]
    assert radius.instances[0] == 6000
    assert abs(rate - alpha) < 0.01


def test_a_per_step_theta_is_the_margin_of_each_step():
    """InflatedForecasts with theta per step: d_min + theta_l / alpha at step l where samples
    exist, d_min where none yet (the warm-up rule)."""
    T = 3
    f = NeighbourForecast.of_box(
        np.zeros((T, 3)), SIZE, 0.0, np.zeros((T, 2, 3)), np.array([[0.5, 0.5], [0, 0], [1, 0]])
    )
    inflated = InflatedForecasts.from_forecasts(
        [f], np.array([0.01, 0.02, 0.04]), 0.1, 0.3, Mode.DRCVAR, T
    )
    np.testing.assert_allclose(inflated.margin[0], [0.3 + 0.1, 0.3, 0.3 + 0.4])


def test_adaptive_calibration_is_refused_where_it_cannot_apply():
    with pytest.raises(ValueError, match="risk.calibration: adaptive needs"):
        load_scenario(
            "scenarios/crossing.yaml",
            {"risk.calibration": "adaptive", "solver.nlp_solver": "ipopt"},
        )
    with pytest.raises(ValueError, match="risk.calibration: adaptive needs"):
        load_scenario(
            "scenarios/crossing.yaml",
            {"risk.calibration": "adaptive", "risk.mode": "deterministic"},
        )


def test_a_run_ends_with_its_theta_and_the_next_run_starts_from_it():
    """With risk.calibration: adaptive the summary gives the agents' last theta_l (and their
    mean); a run given that as risk.calibration_start plans its first period with it."""
    from riskmpc.records.metrics import summarize
    from riskmpc.runtime.lockstep import run_scenario

    quick = {"model.kind": "double_integrator", "mpc.horizon": 8, "risk.n_samples": 3}
    quick.update({"sim.t_final": 6.0, "risk.calibration": "adaptive", "mpc.time_budget_s": 10.0})
    quick["risk.calibration_step"] = 0.05
    first = run_scenario(load_scenario("scenarios/crossing.yaml", quick))
    summary = summarize(first.rollout)
    ends = [summary["agents"][a]["calibrated_theta"] for a in first.rollout.steps]
    for a, steps in first.rollout.steps.items():
        np.testing.assert_array_equal(summary["agents"][a]["calibrated_theta"], steps[-1].theta)
    np.testing.assert_allclose(summary["calibrated_theta_mean"], np.mean(ends, axis=0))
    assert len(summary["calibrated_theta_mean"]) == 8
    start = summary["calibrated_theta_mean"]
    second = run_scenario(
        load_scenario("scenarios/crossing.yaml", {**quick, "risk.calibration_start": start})
    )
    for steps in second.rollout.steps.values():
        np.testing.assert_allclose(steps[0].theta, start)
    fixed = run_scenario(
        load_scenario("scenarios/crossing.yaml", {**quick, "risk.calibration": "off"})
    )
    assert summarize(fixed.rollout)["calibrated_theta_mean"] is None
    with pytest.raises(ValueError, match="risk.calibration_start: needs one theta_l"):
        load_scenario("scenarios/crossing.yaml", {**quick, "risk.calibration_start": [0.1] * 3})
