"""What the agents learn: which predictions enter the error banks, and with which errors.

The expected errors are recomputed from the rollout's recorded true states and broadcast plans
(there is no observation noise here, so what the agents observed is the recorded state).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.config import load_scenario
from riskmpc.records.run_dir import load_audit
from riskmpc.runtime.lockstep import run_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
T = 5
DT = 0.1
# Short double-integrator crossings: 20 control periods, before the robots meet.
SHORT = {
    "model.kind": "double_integrator",
    "mpc.horizon": T,
    "risk.n_samples": 3,
    "sim.t_final": 2.0,
}
PAIRS = (("a1", "a2"), ("a2", "a1"))
SIGMA = 0.05


def _run(setting: str, prediction_std: float = 0.0):
    overrides = SHORT | {"prediction.setting": setting, "noise.prediction_std": prediction_std}
    return run_scenario(load_scenario(CROSSING, overrides)).rollout


@pytest.fixture(scope="module")
def distributed():
    return _run("distributed")


@pytest.fixture(scope="module")
def noisy_distributed():
    return _run("distributed", SIGMA)


def _recorded(rollout, me: str, other: str) -> np.ndarray:
    """Errors agent `me` recorded about `other`, (K, T, 3), NaN where none."""
    return np.array([s.errors[other] for s in rollout.steps[me]])


def _plan_following_errors(rollout, other: str) -> np.ndarray:
    """w^(q)(k) = z_j(k) - z_j(k | k-q), where agent i's prediction made at step m >= 1 is j's
    plan from step m-1 shifted by one row (rows past the end hold the last one); (K, T, 3)."""
    states = rollout.state_array(other)[:, :3]
    plans = [s.plan.positions for s in rollout.steps[other]]
    K = len(rollout.steps[other])
    expected = np.full((K, T, 3), np.nan)
    for k in range(K):
        for q in range(1, T + 1):
            m = k - q  # the step the prediction was made at
            if m >= 1:
                expected[k, q - 1] = states[k] - plans[m - 1][min(1 + q, T)]
    return expected


def test_distributed_agents_learn_nothing_from_the_stand_in_before_the_first_plan(distributed):
    for me, other in PAIRS:
        errors = _recorded(distributed, me, other)
        assert len(errors) == 20
        # Step 0 has nothing to compare; step 1 could only compare against step 0's
        # constant-velocity stand-in, which is not learnt.
        assert np.isnan(errors[:2]).all()
        # From then on, exactly the predictions made from plans (steps >= 1) are compared.
        for k in range(2, len(errors)):
            finite = np.isfinite(errors[k]).all(axis=1)
            np.testing.assert_array_equal(finite, [k - q >= 1 for q in range(1, T + 1)])


def test_distributed_errors_are_the_plan_following_errors(distributed):
    for me, other in PAIRS:
        np.testing.assert_allclose(
            _recorded(distributed, me, other),
            _plan_following_errors(distributed, other),
            rtol=0,
            atol=1e-12,
        )


def test_decentralized_agents_learn_from_their_constant_velocity_predictions():
    rollout = _run("decentralized")
    for me, other in PAIRS:
        errors = _recorded(rollout, me, other)
        x = rollout.state_array(other)
        position, velocity = x[:, :3], x[:, 3:6]
        expected = np.full_like(errors, np.nan)
        for k in range(len(errors)):
            for q in range(1, min(k, T) + 1):
                # The prediction made at k-q from the state observed then, q periods ahead.
                expected[k, q - 1] = position[k] - (position[k - q] + q * DT * velocity[k - q])
        np.testing.assert_allclose(errors, expected, rtol=0, atol=1e-12)
        # Decentralized agents learn from step 0's prediction on (no plan is ever waited for),
        # and the robots accelerate at first, so constant velocity is wrong by a lot.
        assert np.isfinite(errors[1, 0]).all()
        assert np.nanmax(np.abs(errors)) > 0.2


def test_prediction_noise_adds_its_variance_to_the_recorded_errors(noisy_distributed):
    """Each recorded error is the noise-free plan-following error minus one fresh N(0, s^2)
    draw, so the residuals are n i.i.d. N(0, s^2) samples; the bounds are the chi-square
    and normal quantiles at a 1e-6 two-sided level for that n."""
    residuals, recorded, clean = [], [], []
    for me, other in PAIRS:
        errors = _recorded(noisy_distributed, me, other)
        expected = _plan_following_errors(noisy_distributed, other)
        assert np.array_equal(np.isnan(errors), np.isnan(expected))
        keep = np.isfinite(errors)
        residuals.append((errors - expected)[keep])
        recorded.append(errors[keep])
        clean.append(expected[keep])
    residual = np.concatenate(residuals)
    n = residual.size
    assert n == 2 * 3 * (1 + 2 + 3 + 4 + 5 * 14)  # pairs x components x (k, q) with k-q >= 1
    level = 1e-6
    # Sample variance: (n - 1) s^2 / sigma^2 ~ chi^2(n - 1) (mean known to be 0: use n dof).
    low, high = stats.chi2.ppf([level / 2, 1 - level / 2], df=n) / n
    variance = float(np.mean(residual**2)) / SIGMA**2
    assert low < variance < high, (low, variance, high)
    assert abs(residual.mean()) < stats.norm.ppf(1 - level / 2) * SIGMA / np.sqrt(n)
    # The spread of what was recorded is the noise-free spread plus sigma^2, within the same
    # bounds plus the cross term's (its sampling size is |clean| * sigma / sqrt(n)).
    recorded, clean = np.concatenate(recorded), np.concatenate(clean)
    grown = (np.mean(recorded**2) - np.mean(clean**2)) / SIGMA**2
    cross = 2 * stats.norm.ppf(1 - level / 2) * np.sqrt(np.mean(clean**2)) / (SIGMA * np.sqrt(n))
    assert low - cross < grown < high + cross, (grown, low, high, cross)


def _normal_variance_bounds(n: int, level: float = 1e-6) -> tuple[float, float]:
    """Two-sided bounds on mean(x^2) / s^2 for n i.i.d. N(0, s^2) draws (chi-square, n dof)."""
    low, high = stats.chi2.ppf([level / 2, 1 - level / 2], df=n) / n
    return float(low), float(high)


def test_cli_noise_option_perturbs_both_the_observations_and_the_predictions(tmp_path):
    """`riskmpc run --noise s`, read back from the audit records: the predictions differ from
    the shared plans, and the observed positions (recovered as error + prediction) from the true
    states, each by i.i.d. N(0, s^2) draws; every q at a step sees the same observation."""
    out = tmp_path / "run"
    args = ["run", str(CROSSING), "--out", str(out), "--noise", str(SIGMA), "--no-progress"]
    args += ["--horizon", str(T), "--samples", "3", "--set", "model.kind=double_integrator"]
    result = CliRunner().invoke(app, [*args, "--set", "sim.t_final=2.0"])
    assert result.exit_code == 0, result.output
    prediction_noise, observation_noise = [], []
    for me, other in PAIRS:
        mine, theirs = load_audit(out, me), load_audit(out, other)
        predicted = mine["predicted_positions"][:, 0]  # (K, T, 3), rows l = 1..T
        errors = mine["errors"][:, 0]
        plans, truth = theirs["planned_positions"], theirs["state"][:, :3]
        K = len(predicted)
        for m in range(1, K):  # made from the plan broadcast at m - 1, shifted by one row
            rows = np.minimum(np.arange(2, T + 2), T)
            prediction_noise.append(predicted[m] - plans[m - 1][rows])
        for k in range(2, K):
            observed = [errors[k, q - 1] + predicted[k - q, q - 1] for q in range(1, T + 1)]
            observed = np.array([o for o in observed if np.isfinite(o).all()])
            assert len(observed) == min(k - 1, T)
            np.testing.assert_allclose(observed, observed[:1].repeat(len(observed), 0), atol=1e-12)
            observation_noise.append(observed[0] - truth[k])
    for draws in (np.concatenate(prediction_noise).ravel(), np.ravel(observation_noise)):
        low, high = _normal_variance_bounds(draws.size)
        assert low < np.mean(draws**2) / SIGMA**2 < high, (draws.size, np.mean(draws**2))
