"""What `HalfspaceController._solve` hands its QP, against independent computations.

- The QP's objective 1/2 du^T H du + g^T du is the change of the plan's cost (paper eq.
  stagecost, the terminal velocity penalty and a side way's pull) along the linear model,
  computed here by its own recursion.
- Its floor rows keep the descent envelope z + tau v_z above the floor, or no lower than the
  reference's.
- What it counts and returns when the data, the solution or the budget fail.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints import NeighbourForecast
from riskmpc.control import halfspace
from riskmpc.control.halfspace import HalfspaceController
from riskmpc.control.protocol import PeriodProblem, stage_weights
from riskmpc.control.reciprocal import reciprocal_halfspaces
from riskmpc.dynamics import FIREFLY, DoubleIntegrator, Quadrotor
from riskmpc.geometry import box
from riskmpc.solvers.qp import DaqpQP

T, NS = 10, 4
ALPHA, THETA, DMIN = 0.1, 1e-3, 0.3
FLOOR_Z = 0.4


def _forecast(center, size=(1.0, 1.0, 1.0)) -> NeighbourForecast:
    shape = box(size)
    samples = np.tile(np.random.default_rng(0).normal(scale=0.05, size=(NS, 3)), (T, 1, 1))
    return NeighbourForecast(
        np.tile(center, (T, 1)), shape.A, shape.b, samples, np.full((T, NS), 1.0 / NS)
    )


def _static(center, size=(1.0, 1.0, 1.0)) -> NeighbourForecast:
    """A box without error samples (K = O, the margin d_min) and without a plan: an obstacle."""
    shape = box(size)
    return NeighbourForecast(np.tile(center, (T, 1)), shape.A, shape.b, np.zeros((T, NS, 3)),
                             np.zeros((T, NS)))  # fmt: skip


def _sharing(forecast: NeighbourForecast) -> NeighbourForecast:
    """`forecast` with its centres as its shared plan (it gets reciprocal rows)."""
    f = forecast
    return NeighbourForecast(f.centers, f.A, f.b, f.samples, f.weights, f.centers)


def _controller(dynamics, floor_z=None) -> HalfspaceController:
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    return HalfspaceController(dynamics, mpc, SolverConfig(), n_neighbours=1, floor_z=floor_z)


_SOLVE = object()


class _Recording(DaqpQP):
    """DAQP, keeping each call's arguments; `answer` (unless `_SOLVE`) returned instead of its
    solution; each call `seconds` long on `clock` (when given); `partial`: says its later
    priority levels were left as they were."""

    def __init__(self, answer=_SOLVE, clock=None, seconds=0.0, partial=False) -> None:
        super().__init__()
        self.calls: list[tuple] = []
        self.answer, self.clock, self.seconds, self.partial = answer, clock, seconds, partial

    def solve(self, *args):
        self.calls.append(args)
        if self.clock is not None:
            self.clock.sleep(self.seconds)
        solution = super().solve(*args)
        if self.answer is not _SOLVE:
            solution, self.last_failure = self.answer, None
        self.last_partial = self.last_partial or self.partial
        return solution


def _first_solve(c, problem, monkeypatch) -> dict:
    """The arguments of the first `_solve` of a period of `problem` (the committed way)."""
    seen: dict = {}
    solve = HalfspaceController._solve

    def first(self, name, period, goal, reference, lin, gains, normals, pull, force=None, **kw):
        seen.setdefault("args", dict(name=name, period=period, goal=goal, reference=reference,
                                     lin=lin, gains=gains, normals=normals, pull=pull,
                                     force=force, **kw))  # fmt: skip
        return solve(self, name, period, goal, reference, lin, gains, normals, pull, force, **kw)

    monkeypatch.setattr(HalfspaceController, "_solve", first)
    c.step(problem)
    monkeypatch.setattr(HalfspaceController, "_solve", solve)
    return seen["args"]


def _deviations(lin, du: np.ndarray) -> np.ndarray:
    """dx_1..dx_T of dx_{l+1} = A_l dx_l + B_l du_l, dx_0 = 0, (T, n_x): the linear model."""
    A, B = lin
    dx, out = np.zeros(A.shape[1]), []
    for l in range(len(B)):
        dx = A[l] @ dx + B[l] @ du[l]
        out.append(dx)
    return np.array(out)


@pytest.mark.parametrize("pulled", [False, True])
def test_the_qps_objective_is_the_change_of_the_plans_cost(pulled, monkeypatch):
    """1/2 du^T H du + g^T du = J(ref + dx(du), ref_u + du) - J(ref, ref_u) for any du, with
    J = sum_l ||x_l - x_goal||_Q^2 + ||u_l - u_hover||_R^2, + w_T ||v_T||^2, + w_p sum_l
    ||z_l - pull_l||^2 for a side way; on the quadrotor, whose hover input is not zero."""
    c = _controller(Quadrotor(FIREFLY))
    dyn, cfg = c.dynamics, c.config
    x0 = dyn.hover_state(np.array([0.0, 0.0, 1.5]))
    x0[3:6] = [1.0, 0.3, -0.2]
    goal = dyn.hover_state(np.array([6.0, 1.0, 2.0]))
    args = _first_solve(c, PeriodProblem(x0, goal, [_forecast([30.0, 30.0, 1.5])], THETA,
                                         ALPHA, DMIN), monkeypatch)  # fmt: skip
    ref = args["reference"]
    pull = ref.states[1:, :3] + np.array([0.0, 0.8, 0.1]) if pulled else None
    c._qp = qp = _Recording()
    c._solve(**{**args, "pull": pull})
    H, g = qp.calls[0][:2]
    q, r = stage_weights(dyn, cfg)
    hover = dyn.hover_input()

    def cost(states, inputs):
        J = np.sum(q * (states - args["goal"]) ** 2) + np.sum(r * (inputs - hover) ** 2)
        J += cfg.terminal_velocity_weight * np.sum(states[-1, dyn.velocity_index] ** 2)
        if pulled:
            J += cfg.position_weight * np.sum((states[:, :3] - pull) ** 2)
        return J

    base = cost(ref.states[1:], ref.inputs)
    for seed in range(3):
        du = np.random.default_rng(seed).normal(scale=0.3, size=ref.inputs.shape)
        change = cost(ref.states[1:] + _deviations(args["lin"], du), ref.inputs + du) - base
        v = du.ravel()
        assert 0.5 * v @ H @ v + g @ v == pytest.approx(change, rel=1e-9, abs=1e-9)


def _descending(monkeypatch, z: float, vz: float):
    """A double integrator above the floor (z_floor + clearance = FLOOR_Z), descending, pulled
    to a goal under it; the committed way's `_solve` arguments and the controller."""
    c = _controller(DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0), floor_z=FLOOR_Z)
    x0 = c.dynamics.hover_state(np.array([0.0, 0.0, z]))
    x0[5] = vz
    goal = c.dynamics.hover_state(np.array([1.0, 0.0, FLOOR_Z - 3.0]))
    problem = PeriodProblem(x0, goal, [_forecast([30.0, 30.0, 1.5])], THETA, ALPHA, DMIN)
    return c, _first_solve(c, problem, monkeypatch)


def test_the_qps_floor_rows_keep_the_descent_envelope_above_the_floor(monkeypatch):
    """Pulled down, the QP's plan keeps z_l + tau v_z,l >= floor + margin at every step whose
    reference meets it, and no lower than the reference's where it does not (the relaxation
    that du = 0 always meets); along the linear model, which is exact here."""
    c, args = _descending(monkeypatch, z=FLOOR_Z + 1.2, vz=-0.8)
    c._qp = qp = _Recording()
    c._solve(**args)
    ref = args["reference"].states[1:]
    du = DaqpQP().solve(*qp.calls[0])[: T * 3].reshape(T, 3)
    plan = ref + _deviations(args["lin"], du)
    tau, floor = c._descent_tau, FLOOR_Z + halfspace._FLOOR_MARGIN_M
    envelope, ref_envelope = plan[:, 2] + tau * plan[:, 5], ref[:, 2] + tau * ref[:, 5]
    assert np.all(envelope >= np.minimum(floor, ref_envelope) - 1e-6)
    assert np.any(envelope < ref_envelope - 0.05)  # the goal pulls it down, to the floor rows
    _assert_floor_bound_rows(args, qp)  # here the reference is above it at every step


def test_the_qps_floor_rows_are_the_envelope_relaxed_to_the_reference(monkeypatch):
    """A robot diving at the floor (its reference under the envelope at the first steps, above
    it at the last): for every step l the QP has the row dz_l + tau dv_z,l >= min(floor + margin
    - (z_l + tau v_z,l), 0) of the reference's z, v_z; the rows found by the linear model's
    own recursion, so that du = 0 always meets them."""
    c, args = _descending(monkeypatch, z=FLOOR_Z + 0.05, vz=-1.9)
    c._qp = qp = _Recording()
    c._solve(**args)
    A, lba = qp.calls[0][2], qp.calls[0][3]
    tau, ref = c._descent_tau, args["reference"].states[1:]
    units = np.eye(T * 3).reshape(T * 3, T, 3)
    dx = np.array([_deviations(args["lin"], e) for e in units])  # (T n_u, T, n_x)
    rows = (dx[:, :, 2] + tau * dx[:, :, 5]).T  # (T, T n_u): d(z_l + tau v_z,l) / du
    need = np.minimum(FLOOR_Z + halfspace._FLOOR_MARGIN_M - (ref[:, 2] + tau * ref[:, 5]), 0.0)
    ref_envelope = ref[:, 2] + tau * ref[:, 5]
    assert ref_envelope[0] < FLOOR_Z and ref_envelope[-1] > FLOOR_Z + 0.1  # both kinds of step
    for row, low in zip(rows, need, strict=True):
        match = np.flatnonzero(np.all(np.isclose(A, row, atol=1e-12), axis=1))
        assert match.size == 1 and lba[match[0]] == pytest.approx(low, abs=1e-12)
    _assert_floor_bound_rows(args, qp)


def _assert_floor_bound_rows(args, qp) -> None:
    """The floor as a bound on z in the QP, with the envelope's margin: a row dz_l >=
    min(floor + margin - z_l, 0) of the reference's z_l for every step (found by the linear
    model's recursion); the rollout, checked to a millimetre, then keeps the floor."""
    A, lba, ref = qp.calls[0][2], qp.calls[0][3], args["reference"].states[1:]
    units = np.eye(T * 3).reshape(T * 3, T, 3)
    rows = np.array([_deviations(args["lin"], e) for e in units])[:, :, 2].T
    need = np.minimum(FLOOR_Z + halfspace._FLOOR_MARGIN_M - ref[:, 2], 0.0)
    for row, low in zip(rows, need, strict=True):
        match = np.flatnonzero(np.all(np.isclose(A, row, atol=1e-12), axis=1))
        assert match.size == 1 and lba[match[0]] == pytest.approx(low, abs=1e-12)


def test_qp_data_that_is_not_finite_is_counted_and_not_solved(monkeypatch):
    """A reference with a NaN (so g has NaNs, H none) is not handed to the QP: counted once
    as "qp_data"."""
    c, args = _descending(monkeypatch, z=2.0, vz=0.0)
    states = args["reference"].states.copy()
    states[4, 0] = np.nan
    reference = dataclasses.replace(args["reference"], states=states)
    c._qp = qp = _Recording()
    args["period"].failures["qp_data"] = 2  # counts add up over a period's QPs
    assert c._solve(**{**args, "reference": reference}) is None
    assert args["period"].failures["qp_data"] == 3 and qp.calls == []


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_a_model_that_overflows_the_qp_data_is_counted_quietly(monkeypatch):
    """A model whose products overflow (finite, 1e200) makes H and g infinite: counted as
    "qp_data", not solved, and without a floating-point warning (they are expected)."""
    c, args = _descending(monkeypatch, z=2.0, vz=0.0)
    A, B = args["lin"]
    c._qp = qp = _Recording()
    assert c._solve(**{**args, "lin": (np.full_like(A, 1e200), np.full_like(B, 1e200))}) is None
    assert args["period"].failures["qp_data"] == 1 and qp.calls == []


@pytest.mark.parametrize(
    ("answer", "reason"), [(np.full(T * 3, np.nan), "qp:not finite"), (None, "qp:failed")]
)
def test_a_qp_that_gives_no_finite_solution_is_counted_by_its_reason(answer, reason, monkeypatch):
    """A solution with NaNs, or none without a reason from the solver."""
    c, args = _descending(monkeypatch, z=2.0, vz=0.0)
    c._qp = _Recording(answer=answer)
    assert c._solve(**args) is None
    assert args["period"].failures[reason] == 1


def test_a_partial_solution_of_the_braking_qp_is_counted(monkeypatch):
    c, args = _descending(monkeypatch, z=2.0, vz=0.0)
    c._qp = _Recording(partial=True)
    args["period"].failures["qp:partial_accepted"] = 2
    assert c._solve(**{**args, "levels": halfspace._BRAKE_LEVELS}) is not None
    assert args["period"].failures["qp:partial_accepted"] == 3


def _blocked(monkeypatch):
    """A double integrator heading for a neighbour on its way, with no row in the first QP
    (`_ROW_BAND_M` so low that no reference comes near one): rows only from the QP's breaks."""
    c = _controller(DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0))
    x0 = c.dynamics.hover_state(np.array([-1.5, 0.0, 0.0]))
    x0[3] = 1.5
    goal = c.dynamics.hover_state(np.array([6.0, 0.0, 0.0]))
    problem = PeriodProblem(x0, goal, [_forecast([0.5, 0.2, 0.0])], THETA, ALPHA, DMIN)
    args = _first_solve(c, problem, monkeypatch)
    monkeypatch.setattr(halfspace, "_ROW_BAND_M", -1e9)
    return c, args


def test_rows_the_qp_breaks_are_added_until_it_breaks_none(monkeypatch, clock):
    """With time for them: more than one QP, each with more rows than the last, and a plan
    certified by its own rows (no exact check needed); the set-up time measured is that before
    the first QP, not a QP's (here 1 s each)."""
    c, args = _blocked(monkeypatch)
    c._qp = qp = _Recording(clock=clock, seconds=1.0)
    c._before_qp.seconds = 0.0
    period = dataclasses.replace(args["period"], deadline=clock() + 100.0)
    candidate = c._solve(**{**args, "period": period})
    rows = [len(call[2]) for call in qp.calls]
    assert len(rows) >= 2 and rows == sorted(set(rows))
    assert candidate is not None and candidate.checks.certified and not candidate.missed.any()
    assert candidate.checks.certificate.exact_checks == 0
    assert candidate.cost == c._cost(candidate.policy, args["goal"]) < np.inf
    assert 0.0 < c._before_qp.seconds < 0.5  # readings of the clock, no QP's second
    assert "budget:row_rounds" not in period.failures and "qp_rows" not in period.failures


@pytest.mark.parametrize(("qp_s", "cut"), [(0.001, False), (1.0, True)])
def test_a_round_of_rows_starts_only_while_the_budget_lasts(qp_s, cut, monkeypatch, clock):
    """A budget of 0.5 s: with QPs of 1 ms the rounds go on; with a QP of 1 s the deadline
    passes during the first, so no second round; the period says the budget cut its rows
    short, and the first QP's plan is still checked (here: not certified)."""
    c, args = _blocked(monkeypatch)
    c._qp = qp = _Recording(clock=clock, seconds=qp_s)
    period = dataclasses.replace(args["period"], deadline=clock() + 0.5)
    period.failures["budget:row_rounds"] = 3  # counts add up over a period's QPs
    candidate = c._solve(**{**args, "period": period})
    assert candidate is not None and candidate.checks.certified is not cut
    assert (len(qp.calls) == 1) is cut and period.failures["budget:row_rounds"] == 3 + cut
    # The (neighbour, step) pairs its certificate fails, which the next QP is forced to keep.
    missed = candidate.checks.certificate.slack < -c.solver_config.feasibility_tol
    np.testing.assert_array_equal(candidate.missed, missed)
    assert bool(missed.any()) is cut


def test_a_qp_that_keeps_breaking_rows_ends_after_its_rounds(monkeypatch):
    """With one round of rows (`_ROW_ROUNDS`), a QP that broke rows is not solved again: its
    plan is checked, and the period counts the rows left out ("qp_rows")."""
    c, args = _blocked(monkeypatch)
    monkeypatch.setattr(halfspace, "_ROW_ROUNDS", 1)
    c._qp = qp = _Recording()
    args["period"].failures["qp_rows"] = 2
    candidate = c._solve(**args)
    assert len(qp.calls) == 1 and candidate is not None and not candidate.checks.certified
    assert args["period"].failures["qp_rows"] == 3


def test_soft_rows_are_not_added_for_being_broken(monkeypatch):
    """In the braking QP the robots' rows are soft (level 1): one its plan breaks is its choice,
    not a missing row, so no second QP."""
    c, args = _blocked(monkeypatch)
    c._qp = qp = _Recording()
    candidate = c._solve(**{**args, "levels": halfspace._BRAKE_LEVELS})
    assert len(qp.calls) == 1 and candidate is not None and not candidate.checks.certified


def test_a_qp_started_after_the_deadline_still_runs_its_first_round(monkeypatch, clock):
    """The callers decide whether a QP starts (`_no_time`); once `_solve` is called its first
    round runs, with DAQP's time limit at its floor (1 ms)."""
    c, args = _blocked(monkeypatch)
    c._qp = qp = _Recording(clock=clock, seconds=1.0)
    period = dataclasses.replace(args["period"], deadline=clock() - 1.0)
    assert c._solve(**{**args, "period": period}) is not None
    assert len(qp.calls) == 1 and qp.calls[0][-1] == 1e-3


@pytest.mark.parametrize("levels", ["hard", "braking"])
def test_forced_rows_enter_the_first_qp(levels, monkeypatch):
    """`force` (J, T) puts its rows into the first QP whatever the band says, in the committed
    way (one family of rows) and in the braking QP (robots' rows a family of their own)."""
    c, args = _blocked(monkeypatch)
    c._qp = qp = _Recording()
    chosen = halfspace._HARD_LEVELS if levels == "hard" else halfspace._BRAKE_LEVELS
    c._solve(**{**args, "levels": chosen})
    bare = len(qp.calls[0][2])
    qp.calls.clear()
    c._solve(**{**args, "levels": chosen, "force": np.ones((1, T), bool)})
    assert len(qp.calls[0][2]) == bare + T


def test_rows_from_present_positions_get_back_to_their_side_by_mid_horizon(monkeypatch):
    """`reciprocal: positions`: the shared plane moves with both robots, so the committed plan
    may be across it. Row l is held at the reference's own level r_l at once and moves to the
    robot's full side c_l, plus its half of the shortfall s_l, by the middle of the horizon:
    offset_l = h_l + ramp_l (c_l - h_l) + ramp_l s_l, h_l = min(c_l, r_l), ramp_l = min(2l/T, 1);
    c, s from `reciprocal_halfspaces` (tested against brute force in test_swarm_geometry)."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    c = HalfspaceController(dyn, mpc, SolverConfig(), n_neighbours=1,
                            own_size=np.full(3, 0.5), reciprocal="positions")  # fmt: skip
    x0 = dyn.hover_state(np.zeros(3))
    x0[3] = 1.5  # its reference runs on towards the neighbour, across the plane
    near = _sharing(_forecast([1.2, 0.1, 0.0], size=(0.5, 0.5, 0.5)))
    goal = dyn.hover_state(np.array([5.0, 0.0, 0.0]))
    args = _first_solve(c, PeriodProblem(x0, goal, [near], THETA, ALPHA, DMIN), monkeypatch)
    period, problem = args["period"], args["period"].problem
    normals, full, shortfall = reciprocal_halfspaces(
        problem.own_plan, problem.own_half, problem.pair_plans, problem.pair_halves, DMIN
    )
    reached = np.einsum("rtk,tk->rt", normals, args["reference"].states[1:, :3])
    held, ramp = np.minimum(full, reached), np.minimum(2 * np.arange(1, T + 1) / T, 1.0)
    assert np.any(reached < full - 0.05)  # across it at some steps: held there at first
    np.testing.assert_allclose(period.reciprocal_normals, normals)
    np.testing.assert_allclose(
        period.reciprocal_offsets, held + ramp * (full - held) + ramp * shortfall, atol=1e-12
    )


def test_a_far_obstacles_bound_is_the_plans_obstacle_slack(monkeypatch):
    """Both a robot (15 m off) and a static obstacle (25 m off) too far to reach in the horizon:
    the plan's slack to the obstacles is the obstacle's closed-form bound, not the robot's
    (which `fallback:brake-soft` and the escape law read as the obstacles')."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    pillar = _static([25.0, 0.0, 0.0])
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    c = HalfspaceController(dyn, mpc, SolverConfig(), n_neighbours=1, obstacles=(pillar,))
    x0 = dyn.hover_state(np.zeros(3))
    problem = PeriodProblem(x0, x0, [_forecast([0.0, 15.0, 0.0])], THETA, ALPHA, DMIN)
    args = _first_solve(c, problem, monkeypatch)
    far = args["period"].problem.far
    assert sorted(far.index) == [0, 1] and len(args["period"].problem.near_index) == 0
    candidate = c._solve(**args)
    bounds = far.slack(candidate.policy.states[1:, :3])
    robot, obstacle = (bounds[list(far.index).index(k)].min() for k in (0, 1))
    assert robot < obstacle - 5.0  # the robot's bound is the smaller one
    assert candidate.checks.obstacle_slack == pytest.approx(obstacle, abs=1e-12)


def test_a_neighbour_with_reciprocal_rows_is_not_counted_unpaired(monkeypatch):
    """A near robot that shares its plan gets reciprocal rows: its certificate slack is not the
    plan's `unpaired_slack` (the slack to neighbours no shared plane keeps apart), which is
    then the obstacle's alone; without a plan, the robot's slack is."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    pillar = _static([0.0, -2.0, 0.0])
    x0 = dyn.hover_state(np.zeros(3))
    for shared in (True, False):
        c = HalfspaceController(dyn, mpc, SolverConfig(), n_neighbours=1, obstacles=(pillar,),
                                own_size=np.full(3, 0.5), reciprocal="positions")  # fmt: skip
        robot = _forecast([1.6, 0.0, 0.0], size=(0.5, 0.5, 0.5))
        robot = _sharing(robot) if shared else robot
        problem = PeriodProblem(x0, x0, [robot], THETA, ALPHA, DMIN)
        args = _first_solve(c, problem, monkeypatch)
        assert list(args["period"].problem.near_index) == [0, 1]  # the robot, the pillar
        checks = c._solve(**args).checks
        robot_slack, pillar_slack = checks.certificate.slack.min(axis=1)
        assert robot_slack < pillar_slack - 0.1  # the robot is the nearer
        expected = pillar_slack if shared else robot_slack
        assert checks.unpaired_slack == pytest.approx(expected, abs=1e-12)


def test_a_braking_qp_adds_the_obstacles_rows_it_breaks_after_the_robots_soft_ones(monkeypatch):
    """In the braking QP the robots' rows are soft and the obstacles' hard (`_BRAKE_LEVELS`),
    a family each, the robots' first: the rows of a pillar on its way that the QP breaks are
    added (a second QP) although a soft family came before them."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    pillar = _static([0.5, 0.2, 0.0])
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    c = HalfspaceController(dyn, mpc, SolverConfig(), n_neighbours=1, obstacles=(pillar,))
    x0 = dyn.hover_state(np.array([-1.5, 0.0, 0.0]))
    x0[3] = 1.5
    goal = dyn.hover_state(np.array([6.0, 0.0, 0.0]))
    problem = PeriodProblem(x0, goal, [_forecast([-1.0, 2.5, 0.0])], THETA, ALPHA, DMIN)
    args = _first_solve(c, problem, monkeypatch)
    assert sorted(args["period"].static) == [False, True]  # a robot and the pillar, both near
    monkeypatch.setattr(halfspace, "_ROW_BAND_M", -1e9)
    c._qp = qp = _Recording()
    c._solve(**{**args, "levels": halfspace._BRAKE_LEVELS})
    assert len(qp.calls) >= 2 and len(qp.calls[1][2]) > len(qp.calls[0][2])


def test_reciprocal_rows_from_plans_start_from_the_robots_last_shared_plan(monkeypatch):
    """`reciprocal: plans`: the robot's side of each shared plane comes from p_i(l), its last
    shared plan continued one step (its position at k + l + 1 of the last period's plan, the
    last one held), and its own box half extents (here at yaw 0: half its size)."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    size = np.array([1.0, 0.8, 0.6])
    c = HalfspaceController(dyn, mpc, SolverConfig(), n_neighbours=1, own_size=size,
                            reciprocal="plans")  # fmt: skip
    x0 = dyn.hover_state(np.zeros(3))
    x0[3] = 1.0
    robot = _sharing(_forecast([3.0, 0.5, 0.0], size=(0.5, 0.5, 0.5)))
    goal = dyn.hover_state(np.array([6.0, 0.0, 0.0]))
    first = c.step(PeriodProblem(x0, goal, [robot], THETA, ALPHA, DMIN))
    args = _first_solve(c, PeriodProblem(first.states[1], goal, [robot], THETA, ALPHA, DMIN),
                        monkeypatch)  # fmt: skip
    problem = args["period"].problem
    shared = first.states[:, :3]  # z(k|k) .. z(k+T|k)
    expected = shared[np.minimum(np.arange(2, T + 2), T)]
    np.testing.assert_array_equal(problem.own_plan, expected)
    np.testing.assert_allclose(problem.own_half, size / 2)


def test_a_far_neighbours_bound_keeps_the_dr_cvar_margin_and_the_samples_spread(monkeypatch):
    """The far neighbour's closed-form bound is that of K = O ⊕ S_alpha with the paper's margin:
    d_min + theta / alpha, and the largest error sample's norm as the spread."""
    c = _controller(DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0))
    x0 = c.dynamics.hover_state(np.zeros(3))
    robot = _forecast([20.0, 0.0, 0.0])
    args = _first_solve(c, PeriodProblem(x0, x0, [robot], THETA, ALPHA, DMIN), monkeypatch)
    far = args["period"].problem.far
    assert list(far.index) == [0]
    np.testing.assert_allclose(far.margin, DMIN + THETA / ALPHA)
    np.testing.assert_allclose(far.spread, [np.linalg.norm(robot.samples, axis=-1).max(axis=-1)])


def test_past_the_cap_the_nearest_neighbours_are_near_and_the_others_bounded(monkeypatch):
    """`solver.max_neighbours = 1` with two neighbours within reach: the nearer one is worked
    on in full, the other is bounded in closed form (the certificate still covers it)."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    c = HalfspaceController(dyn, mpc, SolverConfig(max_neighbours=1), n_neighbours=2)
    x0 = dyn.hover_state(np.zeros(3))
    x0[3] = 1.5
    near, nearer = _forecast([2.5, 1.5, 0.0]), _forecast([2.0, -1.0, 0.0])
    args = _first_solve(c, PeriodProblem(x0, x0, [near, nearer], THETA, ALPHA, DMIN),
                        monkeypatch)  # fmt: skip
    problem = args["period"].problem
    assert list(problem.near_index) == [1] and list(problem.far.index) == [0]


def _beside(monkeypatch, y: float, speed: float, goal):
    """A double integrator at `speed` along x, beside a long wall whose face is 0.5 m to its
    side (y < 0), pulled to `goal`; the committed way's candidate and the controller."""
    c = _controller(DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0))
    x0 = c.dynamics.hover_state(np.array([0.0, y, 0.0]))
    x0[3] = speed
    wall = _forecast([0.0, y - 1.0, 0.0], size=(60.0, 1.0, 20.0))
    goal = c.dynamics.hover_state(np.asarray(goal, float))
    args = _first_solve(c, PeriodProblem(x0, goal, [wall], THETA, ALPHA, DMIN), monkeypatch)
    return c, args, c._solve(**args)


def test_a_plan_that_makes_no_way_without_a_row_in_its_way_is_not_blocked(monkeypatch):
    """From rest, a plan that must end at rest within the horizon gets less far than the
    stall rule asks, but no row holds it (the wall beside it is in the QP, not in its way):
    `blocked` (which sends the robot round another way) is for plans held by a row."""
    c, args, candidate = _beside(monkeypatch, y=0.0, speed=0.0, goal=[6.0, 0.0, 0.0])
    x0 = args["period"].problem.x0
    assert c._stalled(x0, candidate.policy.states[-1], args["goal"])  # it makes little way
    assert len(args["period"].inflated) == 1 and not candidate.blocked


def test_a_plan_held_by_a_row_that_still_makes_way_is_not_blocked(monkeypatch):
    """At 2 m/s, pulled into the wall beside it: the wall's rows hold the plan, which still
    gets as far as the stall rule asks by its end (not by its first step)."""
    c, args, candidate = _beside(monkeypatch, y=0.0, speed=2.0, goal=[6.0, -3.0, 0.0])
    x0, states = args["period"].problem.x0, candidate.policy.states
    assert not c._stalled(x0, states[-1], args["goal"]) and c._stalled(x0, states[1], args["goal"])
    assert candidate.checks.certified and not candidate.blocked


@pytest.mark.parametrize(("beyond_m", "far"), [(0.05, True), (-0.05, False)])
def test_a_neighbour_is_far_only_beyond_the_robots_reach(beyond_m, far, monkeypatch):
    """A neighbour is bounded in closed form only if its shape, grown by d_min, lies beyond
    how far the robot can fly in the horizon: along the diagonal of its speed bounds, with the
    rollout's tolerance, sqrt(3) v_max (1 + tol) T dt (4.33 m here). 5 cm beyond it: far;
    5 cm short of it: near."""
    c = _controller(DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0))
    reach = np.sqrt(3.0) * 2.0 * (1 + halfspace._BOUND_TOL) * T * c.config.dt
    x = 0.5 + DMIN + reach + beyond_m  # no samples yet: K = O, the margin d_min
    neighbour = _static([x, 0.0, 0.0])
    x0 = c.dynamics.hover_state(np.zeros(3))
    args = _first_solve(c, PeriodProblem(x0, x0, [neighbour], THETA, ALPHA, DMIN), monkeypatch)
    assert (list(args["period"].problem.far.index) == [0]) is far


def test_a_rollout_clips_its_feedback_input_to_both_bounds():
    """`track`: u_l = clip(u_ff,l + K_l (x_l - x_plan,l)) to [u_lb, u_ub], then the model step;
    checked against the double integrator's exact step, at a state that asks for more than
    the bound both ways."""
    dyn = DoubleIntegrator()
    c = _controller(dyn)
    dt, nu, nx = c.config.dt, dyn.n_u, dyn.n_x
    plan = np.zeros((T + 1, nx))
    gains = np.zeros((T, nu, nx))
    gains[:, 0, 0] = -100.0  # x: pushed back hard towards the plan
    gains[:, 1, 1] = -100.0  # y likewise
    x0 = np.array([1.0, -1.0, 0.0, 0.0, 0.0, 0.0])  # x asks for -100 m/s^2, y for +100
    policy = c.track(x0, halfspace.Policy(np.zeros((T, nu)), plan, gains))
    u0 = policy.inputs[0]
    assert u0 == pytest.approx([dyn.u_lb[0], dyn.u_ub[1], 0.0])
    np.testing.assert_allclose(policy.inputs, np.clip(policy.inputs, dyn.u_lb, dyn.u_ub))
    step = np.concatenate([x0[:3] + 0.5 * dt**2 * u0, x0[3:] + dt * u0])
    np.testing.assert_allclose(policy.states[1], step, atol=1e-12)
    np.testing.assert_array_equal(policy.states[0], x0)
    assert policy.gains is gains


def test_a_policy_packs_and_unpacks_with_its_gains():
    rng = np.random.default_rng(3)
    nu, nx = 4, 12
    policy = halfspace.Policy(
        rng.normal(size=(T, nu)), rng.normal(size=(T + 1, nx)), rng.normal(size=(T, nu, nx))
    )
    data = halfspace._pack_policy(policy)
    assert data.size == T * nu + (T + 1) * nx + T * nu * nx
    back = halfspace._unpack_policy(data, T, nx, nu)
    for name in ("inputs", "states", "gains"):
        np.testing.assert_array_equal(getattr(back, name), getattr(policy, name))


def test_a_replanned_period_says_how_long_it_took(monkeypatch):
    """`replan` (and `replay`) time the period again: solve_time_s is that replan's own."""
    dyn = DoubleIntegrator()
    c = _controller(dyn)
    result = c.step(PeriodProblem(np.zeros(6), np.r_[5.0, 0, 0, 0, 0, 0], [_forecast([20.0, 0, 0])],
                                  THETA, ALPHA, DMIN))  # fmt: skip
    record = result.record
    ticks = iter([100.0, 100.25])
    monkeypatch.setattr(halfspace.time, "perf_counter", lambda: next(ticks, 100.25))
    again = c.replan(record.params, record.initial_guess)
    assert again.solve_time_s == pytest.approx(0.25)
    np.testing.assert_array_equal(again.command, result.command)


def test_a_lone_robot_plans_certified_and_its_record_replays():
    """No neighbour and no obstacle: the far set is empty, of the horizon's shapes, and the
    period's record (which packs it) plans the same period again."""
    from riskmpc.control.halfspace_problem import FarNeighbours, HalfspaceProblem

    far = FarNeighbours.empty(T)
    shapes = {"centers": (0, T, 3), "rotation": (0, 3, 3), "half": (0, 3), "spread": (0, T),
              "margin": (0, T), "index": (0,)}  # fmt: skip
    assert {name: getattr(far, name).shape for name in shapes} == shapes
    assert len(far) == 0 and far.slack(np.zeros((T, 3))).shape == (0, T)
    dyn = DoubleIntegrator()
    mpc = MPCConfig(horizon=T, time_budget_s=10.0)
    c = HalfspaceController(dyn, mpc, SolverConfig(), n_neighbours=0)
    goal = np.r_[5.0, 0, 0, 0, 0, 0]
    result = c.step(PeriodProblem(np.zeros(6), goal, [], THETA, ALPHA, DMIN))
    assert result.certified and result.command[0] > 0  # towards the goal
    problem = HalfspaceProblem.unpack(result.record.params, dyn.n_x, T)
    assert len(problem.neighbours) == 0 and len(problem.far) == 0
    again = c.replan(result.record.params, result.record.initial_guess)
    np.testing.assert_array_equal(again.command, result.command)


def test_replay_plans_a_period_of_the_audit_record_from_its_padded_row():
    """The audit record keeps each period's params and initial guess as rows padded with NaN
    to the longest; `replay` takes row `step` without its padding and plans it again."""
    dyn = DoubleIntegrator()
    c = _controller(dyn)
    goal = np.r_[5.0, 0, 0, 0, 0, 0]
    results = [
        c.step(PeriodProblem(x0, goal, [_forecast([20.0, 0, 0])], THETA, ALPHA, DMIN))
        for x0 in (np.zeros(6), np.r_[0.1, 0, 0, 0.5, 0, 0])
    ]

    def padded(rows):
        width = 5 + max(row.size for row in rows)
        return np.array([np.r_[row, np.full(width - row.size, np.nan)] for row in rows])

    audit = {
        "params": padded([r.record.params for r in results]),
        "initial_guess": padded([r.record.initial_guess for r in results]),
    }
    for step, result in enumerate(results):
        again = c.replay(audit, step)
        np.testing.assert_array_equal(again.command, result.command)
        np.testing.assert_array_equal(again.states, result.states)
