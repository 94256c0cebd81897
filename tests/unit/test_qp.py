"""The dense QP of the halfspace path: hard rows, soft rows and priority levels, against
solutions worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from riskmpc.solvers.qp import DaqpQP

# min 1/2 ||x - (5, 5)||^2 over -10 <= x <= 10, with two rows on x_1 that cannot both hold:
# x_1 <= 0 ("down") and 10 x_1 >= 10 ("up", a row ten times longer: x_1 >= 1).
H, G = np.eye(2), -np.array([5.0, 5.0])
A = np.array([[1.0, 0.0], [10.0, 0.0]])
LBA, UBA = np.array([-np.inf, 10.0]), np.array([0.0, np.inf])
LBX, UBX = np.full(2, -10.0), np.full(2, 10.0)


def _solve(priority, A=A, lba=LBA, uba=UBA):
    return DaqpQP().solve(
        H, G, A, lba, uba, LBX, UBX, None if priority is None else np.array(priority)
    )


@pytest.mark.parametrize(
    ("priority", "x_1"),
    [
        ([1, 2], 0.0),  # "down" first: kept exactly, "up" as well as it can be after it
        ([2, 1], 1.0),  # "up" first
        ([0, 3], 0.0),  # "down" hard, "up" soft (levels need not be contiguous)
        ([3, 0], 1.0),
        ([2, 2], 0.5),  # one level: least squares of the violations, whatever the row norms
        ([1, 1], 0.5),  # DAQP's soft rows: the same, the violation far dearer than the cost
    ],
)
def test_rows_of_an_earlier_level_are_kept_first_and_the_cost_decides_the_rest(priority, x_1):
    x = _solve(priority)
    assert x is not None
    assert x[0] == pytest.approx(x_1, abs=1e-4)
    assert x[1] == pytest.approx(5.0, abs=1e-6)  # the free coordinate follows the cost


def test_rows_that_cannot_all_hold_hard_have_no_solution_and_say_so():
    assert _solve(None) is None
    assert _solve([0, 0]) is None
    qp = DaqpQP()
    assert qp.solve(H, G, A, LBA, UBA, LBX, UBX) is None
    assert qp.last_failure == "infeasible"
    assert qp.solve(H, G, A[:1], LBA[:1], UBA[:1], LBX, UBX) is not None
    assert qp.last_failure is None


def test_a_feasible_problem_is_the_same_with_or_without_levels():
    """Only "down": the cost's x_1 = 5 is cut to 0 by it, hard or at any level."""
    one = (A[:1], LBA[:1], UBA[:1])
    for priority in (None, [0], [1], [2]):
        x = _solve(priority, *one)
        # (DAQP's soft rows give way by the cost's pull times rho_soft: 5e-6 here)
        np.testing.assert_allclose(x, [0.0, 5.0], atol=1e-5)
    # The variable bounds stay hard whatever the levels: "x_1 >= 20" can be met only up to 10.
    x = _solve([2], np.array([[1.0, 0.0]]), np.array([20.0]), np.array([np.inf]))
    np.testing.assert_allclose(x, [10.0, 5.0], atol=1e-6)


def _hard_soft_qp():
    """20 variables and 200 soft rows, most of them violated: DAQP takes 201 iterations."""
    rng = np.random.default_rng(1)
    M = rng.normal(size=(20, 20))
    rows = rng.normal(size=(200, 20))
    return (M @ M.T + 20 * np.eye(20), rng.normal(size=20), rows, rng.normal(size=200) + 3.0)


def test_a_time_limit_caps_the_iterations_at_the_time_left_over_their_measured_cost():
    """DAQP reads its clock only every 32nd iteration, and not on every path: a time limit also
    caps its iterations (1.2 x the time left over the running cost of one)."""
    H_, g, rows, low = _hard_soft_qp()
    args = (H_, g, rows, low, np.full(200, np.inf), np.full(20, -np.inf), np.full(20, np.inf))
    soft = np.ones(200, int)
    qp = DaqpQP()
    assert qp.solve(*args, soft) is not None and 0 < qp.iteration_s < 1.0  # measured
    qp.iteration_s = 1.0  # as if every iteration took a second: 120 of them in 100 s
    assert qp.iteration_limit(100.0) == 120
    assert qp.solve(*args, soft, 100.0) is None  # stopped at 120 of the 201 it needs
    qp.iteration_s = 1e-9
    assert qp.iteration_limit(100.0) == 10_000 and qp.iteration_limit(None) == 10_000
    assert qp.solve(*args, soft, 100.0) is not None
    qp.iteration_s = 1.0
    assert qp.iteration_limit(1e-6) == 32  # never fewer than one look at the clock


def _hierarchy(level_1_rows: int, seed: int = 0):
    """40 variables, 5 hard two-sided rows, `level_1_rows` rows at level 1 and 150 at level 2
    that cannot all hold (a_i^T x >= 1 and >= 3 for random a_i, |x| <= 5)."""
    rng = np.random.default_rng(seed)
    n = 40
    A = rng.normal(size=(5 + level_1_rows + 150, n))
    lba = np.r_[np.full(5, -1.0), np.full(level_1_rows, 1.0), np.full(150, 3.0)]
    uba = np.r_[np.full(5, 1.0), np.full(level_1_rows + 150, np.inf)]
    priority = np.r_[np.zeros(5, int), np.ones(level_1_rows, int), np.full(150, 2)]
    return np.eye(n), rng.normal(size=n), A, lba, uba, np.full(n, -5.0), np.full(n, 5.0), priority


@pytest.mark.parametrize("seed", range(4))
def test_a_hierarchy_cut_short_gives_a_point_that_keeps_the_hard_rows_and_says_so(seed):
    H, g, A, lba, uba, lbx, ubx, priority = _hierarchy(3, seed)
    qp = DaqpQP()
    qp.iteration_s = 1e-3  # so that a 1 ns limit caps DAQP at its fewest iterations (32)
    x = qp.solve(H, g, A, lba, uba, lbx, ubx, priority, time_limit_s=1e-9)
    assert x is not None and qp.last_partial and qp.last_failure is None
    hard = priority == 0
    assert np.all(np.abs(A[hard] @ x) <= 1.0 + 1e-6) and np.all(np.abs(x) <= 5.0 + 1e-6)
    # Without the cap the whole hierarchy is solved, and not partially.
    assert DaqpQP().solve(H, g, A, lba, uba, lbx, ubx, priority) is not None


def test_a_hierarchy_cut_short_at_a_point_that_breaks_a_hard_row_is_a_failure():
    H, g, A, lba, uba, lbx, ubx, priority = _hierarchy(60)
    qp = DaqpQP()
    qp.iteration_s = 1e-3
    assert qp.solve(H, g, A, lba, uba, lbx, ubx, priority, time_limit_s=1e-9) is None
    assert qp.last_failure == "partial" and not qp.last_partial


def test_a_partial_point_passes_only_within_the_tolerance_of_every_hard_row_and_bound():
    """The rule that lets a hierarchy cut short stand (`_keeps_hard`): rows of level 0 and the
    bounds within 1e-6, at either side; rows of other levels are not its business."""
    from riskmpc.solvers.qp import _HARD_TOL, _keeps_hard

    A = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    lba, uba = np.array([-1.0, -1.0, 5.0]), np.array([1.0, 1.0, np.inf])
    levels = np.array([0, 0, 1])
    lbx, ubx = np.array([-2.0, -0.5]), np.array([2.0, 0.5])

    def keeps(x):
        return _keeps_hard(np.asarray(x, float), A, lba, uba, lbx, ubx, levels)

    tol = _HARD_TOL
    assert keeps([0.0, 0.0])  # breaks the level-1 row by 5
    assert keeps([1.0, 0.5]) and keeps([-1.0, -0.5])  # rows and bounds at their limits
    assert keeps([1.0 + tol, 0.5 + tol]) and keeps([-1.0 - tol, -0.5 - tol])
    for broken in ([1.0 + 3 * tol, 0.0], [-1.0 - 3 * tol, 0.0], [0.0, 0.5 + 3 * tol]):
        assert not keeps(broken)
    assert not keeps([0.0, -0.5 - 3 * tol]) and not keeps([np.nan, 0.0])


def test_a_hierarchy_without_hard_rows_keeps_its_first_level_as_well_as_it_can():
    """Levels 1 and 2 only: "down" and "up" (level 1) cannot both hold, so level 1 is met in
    least squares (x_1 = 0.5), and level 2 (x_2 <= 2) after it; no level is taken as hard."""
    rows = np.vstack([A, [0.0, 1.0]])
    x = _solve([1, 1, 2], rows, np.r_[LBA, -np.inf], np.r_[UBA, 2.0])
    np.testing.assert_allclose(x, [0.5, 2.0], atol=1e-6)


def test_a_qp_without_rows_is_its_bounded_minimiser():
    x = DaqpQP().solve(H, -np.array([5.0, 50.0]), np.zeros((0, 2)), *[np.zeros(0)] * 2, LBX, UBX)
    np.testing.assert_allclose(x, [5.0, 10.0], atol=1e-9)


def test_daqp_gets_the_time_limit_and_its_own_iteration_cost_is_learned(monkeypatch):
    """The wall-clock limit reaches DAQP (0: none; at least 0.1 ms), and the cost of one
    iteration follows what DAQP reports (seconds over iterations, the earlier QPs at 0.8)."""
    import riskmpc.solvers.qp as qp_module

    calls = []

    def reporting(*args, **kwargs):
        x, fval, flag, info = real(*args, **kwargs)
        calls.append((kwargs["time_limit"], info["iterations"], info["solve_time"]))
        return x, fval, flag, info

    real = qp_module.daqp.solve
    monkeypatch.setattr(qp_module.daqp, "solve", reporting)
    qp = DaqpQP()
    for limit in (None, 0.5, 1e-9):
        qp.solve(H, G, A, LBA, UBA, LBX, UBX, np.array([0, 1]), limit)
    assert [c[0] for c in calls] == [0.0, 0.5, 1e-4]
    seconds = iterations = 0.0
    for _, n, s in calls:
        seconds, iterations = 0.8 * seconds + s, 0.8 * iterations + n
    assert all(n > 0 and s > 0 for _, n, s in calls)
    assert qp.iteration_s == pytest.approx(seconds / iterations, rel=1e-12)
