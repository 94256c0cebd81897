"""The exact check's distance to K = O ⊕ S_alpha on a committed corpus, against independent answers.

tests/data/projection_corpus_sample.npz holds 600 projections recorded from a run of
scenarios/circle16.yaml and 400 generated stress cases (`stress_cases(400, seed=7)`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from riskmpc.geometry import corpus
from riskmpc.geometry.corpus import (
    evaluate,
    load_corpus,
    recording,
    save_corpus,
    stress_cases,
)
from riskmpc.geometry.inflated import BoxFrame, capped_hull_support, inflated_distance

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "projection_corpus_sample.npz"


@pytest.fixture(scope="module")
def sample():
    return load_corpus(SAMPLE)


def _sphere(count: int) -> np.ndarray:
    """Fibonacci points on the unit sphere, (count, 3)."""
    k = np.arange(count) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / count), np.pi * (1 + 5**0.5) * k
    return np.column_stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]
    )


def test_daqp_solves_every_case_and_is_sound_and_exact_against_clarabel(sample):
    assert len(sample) == 1000
    found = evaluate(sample, ["daqp"])
    assert found["methods"]["daqp"]["failures"] == 0
    assert found["methods"]["daqp"]["unsound"] == 0
    assert found["outside"] > 500
    # Outside K, DAQP's bound is the distance to within the solvers' accuracy.
    assert found["methods"]["daqp"]["shortfall_p99_m"] < 1e-5


def test_the_distance_is_the_largest_bound_over_all_directions(sample):
    """dist(r, K) = max over unit n of n^T r - h_O(n) - CVaR_alpha(n^T w) (support functions):
    on a dense set of directions that maximum comes from below, so it never exceeds DAQP's
    answer by more than the grid's coarseness, and never by much falls short of it."""
    normals = _sphere(20000)
    checked = 0
    for case in sample[::10]:
        frame = BoxFrame(case.rotation, case.half)
        bounds = (
            normals @ case.point
            - frame.support(normals)
            - capped_hull_support(normals @ case.samples.T, case.weights, case.alpha)
        )
        brute = float(bounds.max())
        daqp = inflated_distance(
            case.point, frame, case.samples, case.weights, case.alpha, case.guess
        ).lower
        if brute <= 0:  # r in K: both must say so
            assert daqp <= 1e-6 * (1 + np.abs(case.samples).max() + np.abs(case.point).max())
            continue
        checked += 1
        assert daqp >= brute - 1e-9  # the exact normal is at least as good as any on the grid
        # On a grid of 20000 directions (about 0.025 rad apart) the best direction misses the
        # distance by up to ~ 0.025 x the sides of the face or edge that is closest.
        assert daqp <= brute + 0.025 * (1 + np.linalg.norm(case.point))
    assert checked > 40


def test_an_unsound_method_is_caught(sample, monkeypatch):
    def too_far(case):
        value, solved, _ = corpus.METHODS["daqp"](case)
        return value + 0.01, solved, np.inf

    monkeypatch.setitem(corpus.METHODS, "too-far", too_far)
    found = evaluate(sample[:200], ["too-far", "halfspace-bound"])
    assert found["methods"]["too-far"]["unsound"] > 100
    assert found["methods"]["halfspace-bound"]["unsound"] == 0
    with pytest.raises(ValueError, match="methods: unknown"):
        evaluate(sample[:2], ["gjk"])


def test_recording_collects_each_query_and_stops_after_the_block():
    case = stress_cases(1, seed=3)[0]
    frame = BoxFrame(case.rotation, case.half)
    with recording() as cases:
        inflated_distance(case.point, frame, case.samples, case.weights, case.alpha, case.guess)
        inflated_distance(case.point, frame, case.samples, case.weights, case.alpha, case.guess)
    inflated_distance(case.point, frame, case.samples, case.weights, case.alpha, case.guess)
    assert len(cases) == 2
    np.testing.assert_array_equal(cases[0].samples, case.samples)
    np.testing.assert_array_equal(cases[1].point, case.point)


def test_stress_cases_cover_the_degenerate_families_and_round_trip(tmp_path):
    cases = stress_cases(400, seed=2)
    ranks = [np.linalg.matrix_rank(c.samples - c.samples[0], tol=1e-12) for c in cases]
    assert {0, 1, 2, 3} <= set(ranks)  # coincident, collinear, coplanar, general
    products = [c.alpha * c.samples.shape[0] for c in cases]
    assert min(products) < 1 < max(products)
    spreads = [np.ptp(c.samples, axis=0).max() for c in cases if c.samples.shape[0] > 1]
    assert min(s for s in spreads if s > 0) < 1e-8 and max(spreads) > 5
    save_corpus(tmp_path / "c.npz", cases)
    back = load_corpus(tmp_path / "c.npz")
    for a, b in zip(cases, back, strict=True):
        np.testing.assert_array_equal(a.samples, b.samples)
        np.testing.assert_array_equal(a.weights, b.weights)
        assert a.alpha == b.alpha


def test_at_alpha_one_the_distance_is_the_box_distance_from_the_weighted_mean():
    """With alpha = 1 the caps fix p: K is O shifted by the weighted mean of the samples."""
    from riskmpc.geometry import box_point_distance

    rng = np.random.default_rng(5)
    for case in stress_cases(300, seed=11):
        weights = rng.dirichlet(np.ones(case.samples.shape[0]))
        mean = weights @ case.samples
        found = inflated_distance(case.point, case.frame, case.samples, weights, 1.0, case.guess)
        assert found.solved
        expected = box_point_distance(case.point - mean, 2 * case.half, np.zeros(3), case.rotation)
        if expected > 1e-9:
            assert found.lower == pytest.approx(expected, abs=1e-9)
        else:
            assert found.lower <= 1e-9
