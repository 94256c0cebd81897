from __future__ import annotations

import re

import numpy as np
import pytest
from scipy import stats

from riskmpc.prediction import (
    ConstantVelocityPredictor,
    ErrorBank,
    NeighbourTrack,
    NoNoise,
    RandomNoise,
    SharedPlan,
    SharedPlanPredictor,
)
from riskmpc.prediction.noise import DISTRIBUTIONS

NAN = np.nan


# --- predictors -----------------------------------------------------------------------------


def test_constant_velocity_rows_by_hand() -> None:
    track = NeighbourTrack(step=4, position=[1.0, 2.0, 3.0], velocity=[0.5, -1.0, 0.0])
    predicted = ConstantVelocityPredictor().predict(track, horizon=3, dt=0.2)
    expected = [
        [1.0, 2.0, 3.0],
        [1.1, 1.8, 3.0],
        [1.2, 1.6, 3.0],
        [1.3, 1.4, 3.0],
    ]
    np.testing.assert_allclose(predicted, expected, atol=1e-12)


def _plan(step: int) -> SharedPlan:
    # Row m is the plan's position for step `step + m`: (10 + m, -m, 2).
    return SharedPlan(step=step, positions=[[10.0 + m, -float(m), 2.0] for m in range(5)])


def test_shared_plan_shifted_by_elapsed_steps() -> None:
    track = NeighbourTrack(step=7, position=[0, 0, 0], velocity=[9, 9, 9], plan=_plan(step=5))
    predicted = SharedPlanPredictor().predict(track, horizon=2, dt=0.1)
    # elapsed = 2: rows 2, 3, 4 of the plan.
    np.testing.assert_allclose(predicted, [[12, -2, 2], [13, -3, 2], [14, -4, 2]])


def test_shared_plan_holds_last_position_past_its_end() -> None:
    track = NeighbourTrack(step=6, position=[0, 0, 0], velocity=[0, 0, 0], plan=_plan(step=5))
    predicted = SharedPlanPredictor().predict(track, horizon=5, dt=0.1)
    # elapsed = 1: rows 1..4 exist, then the last one (14, -4, 2) is held.
    expected = [[11, -1, 2], [12, -2, 2], [13, -3, 2], [14, -4, 2], [14, -4, 2], [14, -4, 2]]
    np.testing.assert_allclose(predicted, expected)


def test_shared_plan_older_than_its_length_is_all_last_position() -> None:
    track = NeighbourTrack(step=30, position=[0, 0, 0], velocity=[0, 0, 0], plan=_plan(step=5))
    predicted = SharedPlanPredictor().predict(track, horizon=2, dt=0.1)
    np.testing.assert_allclose(predicted, [[14, -4, 2]] * 3)


def test_shared_plan_falls_back_to_constant_velocity_without_plan() -> None:
    track = NeighbourTrack(step=0, position=[1.0, 0.0, 0.0], velocity=[2.0, 0.0, -1.0])
    predicted = SharedPlanPredictor().predict(track, horizon=2, dt=0.5)
    np.testing.assert_allclose(predicted, [[1, 0, 0], [2, 0, -0.5], [3, 0, -1]])


def test_shared_plan_uses_the_given_fallback() -> None:
    class _Fixed:
        def predict(self, track: NeighbourTrack, horizon: int, dt: float) -> np.ndarray:
            return np.full((horizon + 1, 3), 7.0)

    track = NeighbourTrack(step=0, position=[1, 1, 1], velocity=[1, 1, 1])
    predicted = SharedPlanPredictor(fallback=_Fixed()).predict(track, horizon=3, dt=0.1)
    np.testing.assert_allclose(predicted, np.full((4, 3), 7.0))


def test_shared_plan_from_the_future_is_rejected() -> None:
    track = NeighbourTrack(step=4, position=[0, 0, 0], velocity=[0, 0, 0], plan=_plan(step=5))
    with pytest.raises(ValueError, match="track.step"):
        SharedPlanPredictor().predict(track, horizon=2, dt=0.1)


def test_prediction_is_a_copy_of_the_plan() -> None:
    plan = _plan(step=0)
    track = NeighbourTrack(step=0, position=[0, 0, 0], velocity=[0, 0, 0], plan=plan)
    predicted = SharedPlanPredictor().predict(track, horizon=2, dt=0.1)
    predicted[:] = -1.0
    np.testing.assert_allclose(plan.positions[0], [10, 0, 2])


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"step": -1, "position": [0, 0, 0], "velocity": [0, 0, 0]}, "step"),
        ({"step": 1.5, "position": [0, 0, 0], "velocity": [0, 0, 0]}, "step"),
        ({"step": 0, "position": [0, 0], "velocity": [0, 0, 0]}, "position"),
        ({"step": 0, "position": [0, 0, 0], "velocity": [0, NAN, 0]}, "velocity"),
        ({"step": 0, "position": [0, 0, 0], "velocity": [0, 0, 0], "plan": "x"}, "plan"),
    ],
)
def test_neighbour_track_rejects_bad_fields(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        NeighbourTrack(**kwargs)


def test_shared_plan_rejects_bad_positions() -> None:
    with pytest.raises(ValueError, match="positions"):
        SharedPlan(step=0, positions=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="positions"):
        SharedPlan(step=0, positions=np.zeros((0, 3)))


@pytest.mark.parametrize(("horizon", "dt", "name"), [(0, 0.1, "horizon"), (2, 0.0, "dt")])
def test_predictors_reject_bad_horizon_and_dt(horizon: int, dt: float, name: str) -> None:
    track = NeighbourTrack(step=0, position=[0, 0, 0], velocity=[0, 0, 0])
    for predictor in (ConstantVelocityPredictor(), SharedPlanPredictor()):
        with pytest.raises(ValueError, match=name):
            predictor.predict(track, horizon=horizon, dt=dt)


# --- error bank -----------------------------------------------------------------------------
# Hand-made sequence, T = 3, N_s = 2. At step k the neighbour is observed at o_k = (2k, 0, 1)
# and the prediction made at k is P_k[l] = (k + l, k, 0). The q-step error at step k is
# o_k - P_{k-q}[q]; every value below is worked out by hand from these two lines.


def _observed(k: int) -> np.ndarray:
    return np.array([2.0 * k, 0.0, 1.0])


def _prediction(k: int) -> np.ndarray:
    return np.array([[k + l, k, 0.0] for l in range(4)], dtype=float)  # noqa: E741


def _bank_after(steps: list[int]) -> ErrorBank:
    bank = ErrorBank(horizon=3, n_samples=2)
    for k in steps:
        bank.update(k, _observed(k), _prediction(k))
    return bank


def test_error_bank_first_step_has_no_errors() -> None:
    bank = _bank_after([0])
    for q in (1, 2, 3):
        assert bank.samples(q).shape == (0, 3)
    samples, weights = bank.as_arrays()
    np.testing.assert_array_equal(samples, np.zeros((3, 2, 3)))
    np.testing.assert_array_equal(weights, np.zeros((3, 2)))
    assert np.all(np.isnan(bank.last_errors))


def test_error_bank_step_one() -> None:
    bank = _bank_after([0, 1])
    # q=1: o_1 - P_0[1] = (2, 0, 1) - (1, 0, 0).
    np.testing.assert_allclose(bank.samples(1), [[1, 0, 1]])
    assert bank.samples(2).shape == (0, 3)
    assert bank.samples(3).shape == (0, 3)
    np.testing.assert_allclose(bank.last_errors, [[1, 0, 1], [NAN] * 3, [NAN] * 3])
    samples, weights = bank.as_arrays()
    np.testing.assert_allclose(samples[0], [[1, 0, 1], [0, 0, 0]])
    np.testing.assert_allclose(samples[1:], 0.0)
    np.testing.assert_allclose(weights, [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])


def test_error_bank_step_two_warm_up_weights() -> None:
    bank = _bank_after([0, 1, 2])
    # q=1: (4,0,1) - P_1[1]=(2,1,0); q=2: (4,0,1) - P_0[2]=(2,0,0).
    np.testing.assert_allclose(bank.samples(1), [[1, 0, 1], [2, -1, 1]])
    np.testing.assert_allclose(bank.samples(2), [[2, 0, 1]])
    np.testing.assert_allclose(bank.last_errors, [[2, -1, 1], [2, 0, 1], [NAN] * 3])
    samples, weights = bank.as_arrays()
    np.testing.assert_allclose(samples[0], [[1, 0, 1], [2, -1, 1]])
    np.testing.assert_allclose(samples[1], [[2, 0, 1], [0, 0, 0]])
    np.testing.assert_allclose(samples[2], 0.0)
    np.testing.assert_allclose(weights, [[0.5, 0.5], [1.0, 0.0], [0.0, 0.0]])


def test_error_bank_step_three() -> None:
    bank = _bank_after([0, 1, 2, 3])
    # o_3 = (6,0,1); P_2[1]=(3,2,0), P_1[2]=(3,1,0), P_0[3]=(3,0,0).
    np.testing.assert_allclose(bank.last_errors, [[3, -2, 1], [3, -1, 1], [3, 0, 1]])
    # q=1 buffer held (1,0,1),(2,-1,1): the oldest is evicted.
    np.testing.assert_allclose(bank.samples(1), [[2, -1, 1], [3, -2, 1]])
    np.testing.assert_allclose(bank.samples(2), [[2, 0, 1], [3, -1, 1]])
    np.testing.assert_allclose(bank.samples(3), [[3, 0, 1]])
    _, weights = bank.as_arrays()
    np.testing.assert_allclose(weights, [[0.5, 0.5], [0.5, 0.5], [1.0, 0.0]])


def test_error_bank_step_four_evicts_oldest_first() -> None:
    bank = _bank_after([0, 1, 2, 3, 4])
    # o_4 = (8,0,1); P_3[1]=(4,3,0), P_2[2]=(4,2,0), P_1[3]=(4,1,0).
    np.testing.assert_allclose(bank.samples(1), [[3, -2, 1], [4, -3, 1]])
    np.testing.assert_allclose(bank.samples(2), [[3, -1, 1], [4, -2, 1]])
    np.testing.assert_allclose(bank.samples(3), [[3, 0, 1], [4, -1, 1]])
    samples, weights = bank.as_arrays()
    np.testing.assert_allclose(
        samples,
        [[[3, -2, 1], [4, -3, 1]], [[3, -1, 1], [4, -2, 1]], [[3, 0, 1], [4, -1, 1]]],
    )
    np.testing.assert_allclose(weights, np.full((3, 2), 0.5))


def test_error_bank_skipped_step_gives_fewer_errors() -> None:
    bank = _bank_after([0, 1, 2, 3, 4, 6])
    # o_6 = (12,0,1); no P_5, so no q=1 error; P_4[2]=(6,4,0), P_3[3]=(6,3,0).
    np.testing.assert_allclose(bank.last_errors, [[NAN] * 3, [6, -4, 1], [6, -3, 1]])
    np.testing.assert_allclose(bank.samples(1), [[3, -2, 1], [4, -3, 1]])
    np.testing.assert_allclose(bank.samples(2), [[4, -2, 1], [6, -4, 1]])
    np.testing.assert_allclose(bank.samples(3), [[4, -1, 1], [6, -3, 1]])


def test_error_bank_forgets_predictions_older_than_horizon() -> None:
    bank = _bank_after([0, 4])
    # P_0 would serve q = 4 > T at step 4: nothing is recorded.
    assert np.all(np.isnan(bank.last_errors))
    for q in (1, 2, 3):
        assert bank.samples(q).shape == (0, 3)


def test_error_bank_stores_a_copy_of_the_prediction() -> None:
    bank = ErrorBank(horizon=1, n_samples=3)
    prediction = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    bank.update(0, [0.0, 0.0, 0.0], prediction)
    prediction[:] = 100.0
    bank.update(1, [1.5, 1.0, 0.0], prediction)
    np.testing.assert_allclose(bank.samples(1), [[0.5, 0.0, -1.0]])


def test_error_bank_rejects_non_increasing_step() -> None:
    bank = _bank_after([0, 1])
    with pytest.raises(ValueError, match="step"):
        bank.update(1, _observed(1), _prediction(1))
    with pytest.raises(ValueError, match="step"):
        bank.update(0, _observed(0), _prediction(0))


@pytest.mark.parametrize(
    ("horizon", "n_samples", "name"),
    [(0, 2, "horizon"), (3, 0, "n_samples"), (2.5, 2, "horizon"), (3, True, "n_samples")],
)
def test_error_bank_rejects_bad_sizes(horizon: int, n_samples: int, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        ErrorBank(horizon=horizon, n_samples=n_samples)


def test_error_bank_rejects_bad_arrays_and_q() -> None:
    bank = ErrorBank(horizon=3, n_samples=2)
    with pytest.raises(ValueError, match="prediction"):
        bank.update(0, _observed(0), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="observed_position"):
        bank.update(0, [0.0, 0.0], _prediction(0))
    with pytest.raises(ValueError, match="observed_position"):
        bank.update(0, [0.0, NAN, 0.0], _prediction(0))
    for q in (0, 4):
        with pytest.raises(ValueError, match="q"):
            bank.samples(q)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"horizon": 0, "n_samples": 2}, "horizon (horizon steps T) must be an integer >= 1"),
        ({"horizon": 3, "n_samples": 0}, "n_samples (samples per step N_s) must be an integer"),
        ({"horizon": 2.5, "n_samples": 2}, "horizon (horizon steps T) must be an integer >= 1"),
    ],
)
def test_error_bank_size_errors_name_the_field_and_its_meaning(kwargs, message) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        ErrorBank(**kwargs)


def test_error_bank_array_errors_give_the_expected_shape_and_the_bad_step() -> None:
    bank = ErrorBank(horizon=3, n_samples=2)
    with pytest.raises(ValueError, match=re.escape("shape (4, 3) (rows l = 0..T)")):
        bank.update(0, _observed(0), np.zeros((3, 3)))
    for step in (1.5, True):
        with pytest.raises(ValueError, match="step must be an integer control step, got"):
            bank.update(step, _observed(0), _prediction(0))
    for q in (1.5, True, "1"):
        with pytest.raises(ValueError, match="q must be an integer in 1..3"):
            bank.samples(q)


def test_a_fresh_error_bank_has_no_last_errors() -> None:
    bank = ErrorBank(horizon=3, n_samples=2)
    last = bank.last_errors
    assert last.shape == (3, 3) and np.isnan(last).all()


def test_a_prediction_of_none_teaches_nothing_but_errors_are_still_recorded() -> None:
    bank = ErrorBank(horizon=3, n_samples=2)
    bank.update(0, _observed(0), _prediction(0))
    bank.update(1, _observed(1), None)  # e.g. the distributed stand-in before a plan
    np.testing.assert_allclose(bank.last_errors[0], [1, 0, 1])  # from P_0, as before
    bank.update(2, _observed(2), _prediction(2))
    # q=2 from P_0: (4, 0, 1) - (2, 0, 0); nothing from step 1 for q=1.
    np.testing.assert_allclose(bank.last_errors, [[NAN] * 3, [2, 0, 1], [NAN] * 3])
    np.testing.assert_allclose(bank.samples(1), [[1, 0, 1]])


def test_error_bank_last_errors_is_a_copy() -> None:
    bank = _bank_after([0, 1])
    bank.last_errors[0] = 99.0
    np.testing.assert_allclose(bank.last_errors[0], [1, 0, 1])


# --- noise ----------------------------------------------------------------------------------


def test_gaussian_noise_reproducible_with_same_seed() -> None:
    values = np.arange(12.0).reshape(4, 3)
    a = RandomNoise(0.3, np.random.default_rng(42)).perturb(values)
    b = RandomNoise(0.3, np.random.default_rng(42)).perturb(values)
    c = RandomNoise(0.3, np.random.default_rng(43)).perturb(values)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == values.shape


def test_gaussian_noise_statistics_and_input_untouched() -> None:
    values = np.full((100_000, 3), 5.0)
    perturbed = RandomNoise(0.2, np.random.default_rng(0)).perturb(values)
    np.testing.assert_array_equal(values, 5.0)
    deviation = perturbed - 5.0
    # 300k draws: std of the sample std ~ 0.2 / sqrt(6e5) ~ 2.6e-4, of the mean ~ 3.7e-4.
    np.testing.assert_allclose(deviation.std(), 0.2, atol=2e-3)
    np.testing.assert_allclose(deviation.mean(), 0.0, atol=2e-3)
    # Entries are independent: the sample correlation of x and y columns is ~ 0.
    assert abs(np.corrcoef(deviation[:, 0], deviation[:, 1])[0, 1]) < 0.02


def test_zero_sigma_and_no_noise_return_new_equal_arrays() -> None:
    values = np.array([[1.0, 2.0, 3.0]])
    for noise in (NoNoise(), RandomNoise(0.0, np.random.default_rng(1))):
        out = noise.perturb(values)
        np.testing.assert_array_equal(out, values)
        assert out is not values
        out[0, 0] = -1.0
        assert values[0, 0] == 1.0


@pytest.mark.parametrize(
    ("distribution", "reference"),
    [
        ("gaussian", stats.norm(scale=0.2)),
        ("student_t", stats.t(3, scale=0.2 / np.sqrt(3.0))),
        ("laplace", stats.laplace(scale=0.2 / np.sqrt(2.0))),
    ],
)
def test_each_noise_distribution_is_its_law_with_the_given_std_and_bias(distribution, reference):
    """Against scipy.stats' distributions (Kolmogorov-Smirnov), each with std sigma = 0.2; the
    bias shifts the mean per axis and nothing else."""
    bias = np.array([0.1, -0.2, 0.0])
    values = np.zeros((20_000, 3))
    out = RandomNoise(0.2, np.random.default_rng(5), distribution, bias).perturb(values)
    np.testing.assert_array_equal(values, 0.0)
    for axis in range(3):
        assert stats.kstest(out[:, axis] - bias[axis], reference.cdf).pvalue > 1e-3
    np.testing.assert_allclose(reference.std(), 0.2, rtol=1e-12)
    others = [d for d in DISTRIBUTIONS if d != distribution]
    for other in others:  # the test tells the shapes apart
        law = {
            "gaussian": stats.norm(scale=0.2),
            "student_t": stats.t(3, scale=0.2 / np.sqrt(3.0)),
            "laplace": stats.laplace(scale=0.2 / np.sqrt(2.0)),
        }[other]
        assert stats.kstest(out[:, 2], law.cdf).pvalue < 1e-3


def test_noise_rejects_an_unknown_distribution() -> None:
    with pytest.raises(ValueError, match="distribution must be one of"):
        RandomNoise(0.1, np.random.default_rng(0), "cauchy")


@pytest.mark.parametrize("sigma", [-0.1, NAN, np.inf])
def test_gaussian_noise_rejects_bad_sigma(sigma: float) -> None:
    with pytest.raises(ValueError, match="sigma"):
        RandomNoise(sigma, np.random.default_rng(0))


def test_gaussian_noise_rejects_non_generator() -> None:
    with pytest.raises(ValueError, match="rng"):
        RandomNoise(0.1, 0)  # type: ignore[arg-type]


def test_error_bank_equals_the_definition_over_random_gaps_and_missing_predictions() -> None:
    """Against w^(q)_k = o_k - P_{k-q}[q] kept in a plain list per q (the last N_s of them)."""
    rng = np.random.default_rng(3)
    T, n_s = 5, 3
    bank = ErrorBank(T, n_s)
    made: dict[int, np.ndarray] = {}
    expected: list[list[np.ndarray]] = [[] for _ in range(T)]
    k = 0
    for _ in range(60):
        k += int(rng.integers(1, 3))  # steps skipped now and then
        observed = rng.normal(size=3)
        prediction = rng.normal(size=(T + 1, 3)) if rng.random() < 0.8 else None
        for q in range(1, T + 1):
            if k - q in made:
                expected[q - 1].append(observed - made[k - q][q])
        if prediction is not None:
            made[k] = prediction
        bank.update(k, observed, prediction)
        samples, weights = bank.as_arrays()
        for q in range(1, T + 1):
            kept = np.array(expected[q - 1][-n_s:]).reshape(-1, 3)
            np.testing.assert_array_equal(bank.samples(q), kept)
            np.testing.assert_array_equal(samples[q - 1, : len(kept)], kept)
            assert weights[q - 1].sum() == pytest.approx(1.0 if len(kept) else 0.0)


def test_a_scenario_s_noise_shape_and_bias_reach_its_agents() -> None:
    from riskmpc.config import load_scenario
    from riskmpc.runner import build_agent, make_dynamics

    scenario = load_scenario(
        "scenarios/crossing.yaml",
        {
            "noise.prediction_std": 0.2,
            "noise.observation_std": 0.1,
            "noise.distribution": "laplace",
            "noise.prediction_bias": [0.5, 0.0, -0.25],
        },
    )
    agent, observation = build_agent(scenario, make_dynamics(scenario.model), "a1")
    drawn = agent.prediction_noise.perturb(np.zeros((20_000, 3)))
    np.testing.assert_allclose(drawn.mean(axis=0), [0.5, 0.0, -0.25], atol=0.01)
    law = stats.laplace(loc=0.5, scale=0.2 / np.sqrt(2.0))
    assert stats.kstest(drawn[:, 0], law.cdf).pvalue > 1e-3
    seen = observation.perturb(np.zeros((20_000, 3)))
    np.testing.assert_allclose(seen.mean(axis=0), 0.0, atol=0.01)  # no bias on observations
    assert stats.kstest(seen[:, 1], stats.laplace(scale=0.1 / np.sqrt(2.0)).cdf).pvalue > 1e-3


def test_a_shift_steps_both_stds_up_from_its_time_on_and_not_the_bias() -> None:
    """noise.shift_at_s = 2 s at dt = 0.1 s: the stds are sigma before step 20 and 3 sigma from
    it on (Kolmogorov-Smirnov against the scaled Gaussian), in both noises of an agent."""
    from riskmpc.config import load_scenario
    from riskmpc.runner import build_agent, make_dynamics

    scenario = load_scenario(
        "scenarios/crossing.yaml",
        {
            "noise.prediction_std": 0.1,
            "noise.observation_std": 0.05,
            "noise.prediction_bias": [0.2, 0.0, 0.0],
            "noise.shift_at_s": 2.0,
            "noise.shift_factor": 3.0,
        },
    )
    assert scenario.mpc.dt == pytest.approx(0.1)
    agent, observation = build_agent(scenario, make_dynamics(scenario.model), "a1")
    for noise, sigma, bias in ((agent.prediction_noise, 0.1, 0.2), (observation, 0.05, 0.0)):
        for step, std in ((0, sigma), (19, sigma), (20, 3 * sigma), (500, 3 * sigma)):
            drawn = noise.perturb(np.zeros((20_000, 3)), step)
            assert stats.kstest(drawn[:, 0] - bias, stats.norm(scale=std).cdf).pvalue > 1e-3
            assert stats.kstest(drawn[:, 1], stats.norm(scale=std).cdf).pvalue > 1e-3
        # ... and the test tells the two apart
        later = noise.perturb(np.zeros((20_000, 3)), 20)
        assert stats.kstest(later[:, 1], stats.norm(scale=sigma).cdf).pvalue < 1e-3
    with pytest.raises(ValueError, match="shift_factor"):
        RandomNoise(0.1, np.random.default_rng(0), shift_step=3, shift_factor=0.0)
