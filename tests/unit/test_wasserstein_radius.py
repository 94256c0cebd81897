"""The Wasserstein-1 distance and the radius the guarantee needs, against independent answers."""

from __future__ import annotations

import itertools
import json
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from scipy.optimize import linprog
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.experiments.wasserstein_radius import error_distributions, radius_rows
from riskmpc.records.run_dir import load_audit
from riskmpc.risk import wasserstein1

CROSSING = Path(__file__).parents[2] / "docs" / "data" / "calibrate" / "crossing"


def _transport_lp(a, b, p, q) -> float:
    """W1 as scipy's HiGHS solves the transport LP: min <C, X>, X 1 = p, X^T 1 = q, X >= 0."""
    cost = np.linalg.norm(a[:, None] - b[None], axis=-1)
    n, m = cost.shape
    rows = np.vstack([np.kron(np.eye(n), np.ones(m)), np.kron(np.ones(n), np.eye(m))])
    result = linprog(cost.ravel(), A_eq=rows, b_eq=np.concatenate([p, q]), method="highs")
    assert result.status == 0
    return float(result.fun)


def test_w1_on_a_line_is_scipys_one_dimensional_distance():
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=7), rng.standard_t(3, size=12) + 0.4
    p, q = rng.dirichlet(np.ones(7)), rng.dirichlet(np.ones(12))
    on_line = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    expected = stats.wasserstein_distance(x, y, p, q)
    assert wasserstein1(x[:, None] * on_line, y[:, None] * on_line, p, q) == pytest.approx(expected)


def test_w1_of_equal_uniform_sets_is_the_best_permutation():
    # Birkhoff: between two uniform sets of n atoms an optimal plan is a permutation.
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(6, 3)), rng.normal(size=(6, 3)) * 2.0
    cost = np.linalg.norm(a[:, None] - b[None], axis=-1)
    best = min(cost[range(6), list(s)].mean() for s in itertools.permutations(range(6)))
    assert wasserstein1(a, b) == pytest.approx(best)


def test_w1_with_unequal_weights_and_sizes_is_the_transport_lp():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(10, 3)), rng.laplace(size=(23, 3)) + [0.3, 0.0, -0.2]
    p, q = rng.dirichlet(np.ones(10)), rng.dirichlet(np.ones(23))
    assert wasserstein1(a, b, p, q) == pytest.approx(_transport_lp(a, b, p, q), rel=1e-7)


def test_w1_of_a_translated_set_is_the_length_of_the_shift():
    # Lower bound by Kantorovich-Rubinstein with f(x) = u^T x, upper bound by x -> x + v.
    a = np.random.default_rng(4).normal(size=(9, 3))
    v = np.array([0.3, -0.4, 1.2])
    assert wasserstein1(a, a + v) == pytest.approx(np.linalg.norm(v))


@pytest.mark.parametrize(
    ("a", "weights", "message"),
    [
        (np.zeros((3, 2)), None, "samples must have shape"),
        (np.array([[0.0, np.nan, 0.0]]), None, "finite"),
        (np.zeros((2, 3)), [0.7, 0.7], "sum to 1"),
    ],
)
def test_w1_refuses_bad_input_by_name(a, weights, message):
    with pytest.raises(ValueError, match=message):
        wasserstein1(a, np.zeros((2, 3)), weights)


def _two_point_case(banks: np.ndarray, l: int = 1, theta: float = 0.001) -> dict:
    """P = 1/2 at +e_x and 1/2 at -e_x (100 errors), with the given full banks."""
    e = np.array([1.0, 0.0, 0.0])
    errors = np.array([e, -e] * 50)
    return {"l": l, "errors": errors, "banks": banks, "theta": np.full(len(banks), theta)}


def test_the_iid_radius_is_the_binomial_quantile_of_a_two_point_distribution():
    # N i.i.d. draws from the two points put B ~ Bin(N, 1/2) on +e: the plan moves |B/N - 1/2|
    # of mass over 2 m, so W1 = 2 |B/N - 1/2|. For N = 10, P(W1 <= 0.4) = 912/1024 < 0.95 and
    # P(W1 <= 0.6) = 1002/1024 >= 0.95: the 95 % quantile is 0.6 m.
    n_s = 10
    w1 = 2 * np.abs(np.arange(n_s + 1) / n_s - 0.5)
    cdf = {v: stats.binom.pmf(np.flatnonzero(w1 <= v + 1e-12), n_s, 0.5).sum() for v in (0.4, 0.6)}
    assert cdf[0.4] < 0.95 <= cdf[0.6]
    bank = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]] * 5)
    table = radius_rows([_two_point_case(bank[None])], beta=0.05, draws=2000, seed=7)
    assert table["iid_radius_m"].iloc[0] == pytest.approx(0.6)


def test_the_bank_radius_is_the_distance_of_each_bank_to_the_run_s_errors():
    e = np.array([1.0, 0.0, 0.0])
    balanced = np.array([e, -e] * 5)  # the run's own distribution: W1 = 0
    lopsided = np.array([e] * 8 + [-e] * 2)  # 0.3 of mass too many on +e, moved 2 m: 0.6
    one_sided = np.array([e] * 10)  # half the mass moved 2 m: 1.0
    banks = np.stack([balanced, lopsided, one_sided, one_sided])
    table = radius_rows([_two_point_case(banks, theta=0.02)], beta=0.25, draws=10)
    row = table.iloc[0]
    assert row["bank_radius_median_m"] == pytest.approx(0.8)  # median of 0, 0.6, 1, 1
    assert row["bank_radius_m"] == pytest.approx(1.0)  # the 75 % quantile
    assert (row["pairs"], row["n_s"], row["errors_median"]) == (1, 10, 100)
    assert row["theta_m"] == pytest.approx(0.02)


def test_steps_are_rows_and_cases_without_a_full_bank_are_left_out():
    e = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]] * 5)
    no_bank = dict(_two_point_case(e[None], l=3), banks=np.zeros((0, 10, 3)))
    table = radius_rows([_two_point_case(e[None], l=2), no_bank], draws=5)
    assert table["l"].tolist() == [2]
    with pytest.raises(ValueError, match="no neighbour with a full error bank"):
        radius_rows([no_bank], draws=5)
    with pytest.raises(ValueError, match="beta must lie in"):
        radius_rows([no_bank], beta=1.0)


def test_each_full_bank_is_the_last_errors_of_its_neighbour_and_step():
    # Rebuilt from the audit's `errors` stream alone, independent of its `samples`.
    cases = error_distributions(CROSSING)
    assert {(c["agent"], c["neighbour"]) for c in cases} == {("a1", "a2"), ("a2", "a1")}
    audit = load_audit(CROSSING, "a1")
    for case in (c for c in cases if c["agent"] == "a1" and c["l"] in (1, 7, 20)):
        stream = audit["errors"][:, 0, case["l"] - 1]
        seen = np.cumsum(np.all(np.isfinite(stream), axis=1))
        full = [k for k in range(len(stream)) if seen[k] >= 10]
        assert len(case["banks"]) == len(full) > 0
        finite = stream[np.all(np.isfinite(stream), axis=1)]
        for bank, k in zip(case["banks"], full, strict=True):
            expected = finite[seen[k] - 10 : seen[k]]
            np.testing.assert_allclose(np.sort(bank, axis=0), np.sort(expected, axis=0))
        np.testing.assert_array_equal(case["errors"], finite)


def test_calibrate_radius_writes_the_table_and_its_figure(tmp_path):
    out = tmp_path / "radius.csv"
    args = ["calibrate", str(CROSSING), "--radius", str(out), "--draws", "5"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out)
    assert table["l"].tolist() == list(range(1, 21))
    assert (table["theta_m"] == 0.001).all()  # the run's theta, from its audit
    # The bank radius of l = 1, recomputed from the cases directly.
    cases = [c for c in error_distributions(CROSSING) if c["l"] == 1]
    w1 = [wasserstein1(b, c["errors"]) for c in cases for b in c["banks"]]
    assert table["bank_radius_median_m"].iloc[0] == pytest.approx(np.median(w1))
    assert (tmp_path / "radius.png").is_file() and (tmp_path / "radius.svg").is_file()
    meta = json.loads((tmp_path / "radius.json").read_text())
    assert (meta["draws"], meta["beta"], meta["run_dirs"]) == (5, 0.05, [str(CROSSING)])
    assert meta["versions"]["pot"] == metadata.version("pot")
    assert "Wasserstein radius the guarantee needs" in result.output
