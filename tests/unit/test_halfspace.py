"""The halfspace controller: its plans, each branch of its fallback chain, its replay."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import count_daqp_solves
from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints import NeighbourForecast
from riskmpc.control import halfspace
from riskmpc.control.certificate import InflatedForecasts, certify
from riskmpc.control.halfspace import HalfspaceController, Policy
from riskmpc.control.protocol import PeriodProblem
from riskmpc.dynamics import DoubleIntegrator, Quadrotor
from riskmpc.geometry import box, point_distance
from riskmpc.geometry.inflated import project_inflated
from riskmpc.solvers.qp import DaqpQP
from riskmpc.types import Mode, SolveStatus

T, NS = 10, 4
# A budget no period here comes near, so that a loaded machine (a mutation run) cuts none;
# the tests of the budget set their own.
BUDGET_S = 10.0
ALPHA, THETA, DMIN = 0.1, 1e-3, 0.3


def _controller(dynamics=None, robust=True, n_neighbours=1, **mpc) -> HalfspaceController:
    dynamics = dynamics or DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    return HalfspaceController(
        dynamics,
        MPCConfig(horizon=T, **{"time_budget_s": BUDGET_S, **mpc}),
        SolverConfig(),
        n_neighbours=n_neighbours,
        mode=Mode.DRCVAR if robust else Mode.DETERMINISTIC,
    )


def _state(controller, position, velocity=(0.0, 0.0, 0.0)):
    x = controller.dynamics.hover_state(np.asarray(position, float))
    x[3:6] = velocity
    return x


def _forecast(center, size=(2.0, 2.0, 2.0), samples=None, seed=0):
    """A static neighbour; the same error samples at every step unless given per step."""
    shape = box(size)
    rng = np.random.default_rng(seed)
    if samples is None:
        samples = np.tile(rng.normal(scale=0.05, size=(NS, 3)), (T, 1, 1))
    return NeighbourForecast(
        np.tile(center, (T, 1)), shape.A, shape.b, samples, np.full((T, NS), 1.0 / NS)
    )


def _exact_margin(plan, forecast):
    """min over steps of dist(z_i - z_j, O ⊕ S_alpha) - d_min - theta / alpha (Clarabel)."""
    shape = box((2.0, 2.0, 2.0))
    gaps = [
        project_inflated(
            plan[l + 1, :3] - forecast.centers[l],
            shape,
            forecast.samples[l],
            forecast.weights[l] / ALPHA,
        ).distance
        for l in range(T)
    ]
    return min(gaps) - DMIN - THETA / ALPHA


FAR = _forecast([50.0, 50.0, 0.0])


def test_free_flight_heads_for_the_goal_and_is_certified():
    c = _controller()
    x0, goal = _state(c, [0, 0, 0]), _state(c, [5, 0, 0])
    r = c.step(PeriodProblem(x0, goal, [FAR], THETA, ALPHA, DMIN))
    assert r.status is SolveStatus.OK and r.certified
    assert r.solver_status == "certified:committed"
    assert r.states[-1, 0] > 0.5  # it moves towards the goal (and stops within 1 s) ...
    assert r.command[0] > 0.0
    np.testing.assert_allclose(r.states[1:, 1:3], 0.0, atol=1e-6)  # ... straight
    assert r.qps == 1  # nothing blocks it: one QP, no other way round tried


def test_a_neighbour_in_the_way_is_passed_on_the_right_with_the_exact_margin():
    c = _controller()
    x0, goal = _state(c, [-3.0, 0.0, 0.0], [1.5, 0, 0]), _state(c, [6.0, 0.0, 0.0])
    nbr = _forecast([0.0, 0.0, 0.0])
    lateral = []
    for _ in range(25):
        r = c.step(PeriodProblem(x0, goal, [nbr], THETA, ALPHA, DMIN))
        assert r.certified
        if r.status is SolveStatus.OK:
            assert _exact_margin(r.states, nbr) >= -1e-6
        lateral.append(r.states[1, 1])
        x0 = r.states[1]
    assert min(lateral) < -1.0  # heading +x, it keeps right (negative y) round the box
    assert max(lateral) < 1e-6


def test_a_period_reports_its_qps_and_daqps_iterations_apart(monkeypatch):
    """`qps` counts the QPs a period solved, `iterations` DAQP's iterations over all of them,
    as DAQP itself reports them."""
    reported = count_daqp_solves(monkeypatch)
    c = _controller()
    x0, goal = _state(c, [-3.0, 0.0, 0.0], [1.5, 0, 0]), _state(c, [6.0, 0.0, 0.0])
    nbr = _forecast([0.0, 0.0, 0.0])
    for _ in range(5):
        reported.clear()
        r = c.step(PeriodProblem(x0, goal, [nbr], THETA, ALPHA, DMIN))
        assert r.qps == len(reported) >= 1
        assert r.iterations == sum(reported)
        x0 = r.states[1]
    assert r.iterations > r.qps  # the box in the way: DAQP iterates (not one QP, one count)


def test_a_robot_inside_a_neighbour_shape_brakes_without_a_plan():
    c = _controller()
    x0, goal = _state(c, [0, 0, 0], [1.0, 0, 0]), _state(c, [5, 0, 0])
    trapped = _forecast([0.0, 0.0, 0.0], size=(40.0, 40.0, 40.0))
    r = c.step(PeriodProblem(x0, goal, [trapped], THETA, ALPHA, DMIN))
    assert r.status is SolveStatus.FALLBACK_BRAKE and not r.certified
    assert r.solver_status == "fallback:brake"  # the braking QP, half-spaces softened
    assert r.max_violation > 10.0  # how far the braking plan is from being certified [m]
    # It gets out of the shape faster than the model's braking input (which only slows down).
    inflated = InflatedForecasts.from_forecasts([trapped], THETA, ALPHA, DMIN, Mode.DRCVAR, T)
    braking = c.brake_rollout(x0)
    assert (
        certify(r.states[1:, :3], inflated).slack.sum()
        > certify(braking.states[1:, :3], inflated).slack.sum() + 1.0
    )
    # Without time left for that QP, the braking input itself.
    spent = _controller(time_budget_s=1e-9).step(
        PeriodProblem(x0, goal, [trapped], THETA, ALPHA, DMIN)
    )
    assert spent.solver_status.startswith("fallback:brake-input")
    np.testing.assert_allclose(spent.command, c.dynamics.brake_input(x0))


def test_no_qp_within_the_budget_follows_the_committed_plan_while_it_passes_then_brakes():
    c = _controller()
    x0, goal = _state(c, [0, 0, 0]), _state(c, [5, 0, 0])
    ok = c.step(PeriodProblem(x0, goal, [FAR], THETA, ALPHA, DMIN))
    assert ok.status is SolveStatus.OK
    broke = _controller(time_budget_s=1e-9)
    broke.restore(c.snapshot())
    shifted = broke.step(PeriodProblem(ok.states[1], goal, [FAR], THETA, ALPHA, DMIN))
    assert shifted.status is SolveStatus.FALLBACK_SHIFTED and shifted.certified
    assert shifted.qps == 0 and "(time budget)" in shifted.solver_status
    # The plant followed the plan exactly, so the feedback adds nothing to its next input.
    np.testing.assert_allclose(shifted.command, ok.inputs[1], atol=1e-9)
    np.testing.assert_allclose(shifted.states[: T - 1], ok.states[1:T], atol=1e-9)
    # A neighbour now predicted on that plan: the plan no longer passes, so it brakes.
    ahead = _forecast(ok.states[T // 2, :3] + [1.2, 0.0, 0.0])
    blocked = broke.step(PeriodProblem(shifted.states[1], goal, [ahead], THETA, ALPHA, DMIN))
    assert blocked.status is SolveStatus.FALLBACK_BRAKE and not blocked.certified
    assert blocked.solver_status.startswith("fallback:brake-input")  # no time for a QP
    np.testing.assert_allclose(blocked.command, c.dynamics.brake_input(shifted.states[1]))


def test_the_committed_plan_continued_past_its_horizon_holds_its_end_at_rest():
    """Every plan ends at rest (the terminal set), so continued past its end it hovers there:
    the plan the neighbours planned around never runs out."""
    c = _controller()
    x0, goal = _state(c, [0, 0, 0]), _state(c, [5, 0, 0])
    ok = c.step(PeriodProblem(x0, goal, [FAR], THETA, ALPHA, DMIN))
    assert np.abs(ok.states[-1, 3:6]).max() <= 0.05 + 1e-6  # at rest at step T
    broke = _controller(time_budget_s=1e-9)
    broke.restore(c.snapshot())
    x, results = ok.states[1], []
    for _ in range(2 * T):
        r = broke.step(PeriodProblem(x, goal, [FAR], THETA, ALPHA, DMIN))
        results.append(r)
        x = r.states[1]
    assert [r.solver_status for r in results] == ["fallback:shifted (time budget)"] * (2 * T)
    assert all(r.certified for r in results)
    # It ends where the plan ended, and stays there.
    np.testing.assert_allclose(x[:3], ok.states[-1, :3], atol=0.05)
    np.testing.assert_allclose(results[-1].states[:, :3], np.tile(x[:3], (T + 1, 1)), atol=0.05)


def test_a_qp_solution_with_a_nan_is_refused():
    class NaNSolver(DaqpQP):
        def solve(self, H, g, A, lba, uba, lbx, ubx, priority=None, time_limit_s=None):
            return np.full(len(g), np.nan)

    c = _controller()
    c._qp = NaNSolver()
    x0, goal = _state(c, [0, 0, 0]), _state(c, [5, 0, 0])
    r = c.step(PeriodProblem(x0, goal, [FAR], THETA, ALPHA, DMIN))
    assert r.status is SolveStatus.FALLBACK_BRAKE
    assert np.all(np.isfinite(r.command))


def test_the_deterministic_mode_ignores_the_samples_and_drcvar_keeps_its_margin():
    x0 = np.array([-3.0, -0.5, 0.0, 1.5, 0.0, 0.0])
    goal = np.array([6.0, -0.5, 0.0, 0.0, 0.0, 0.0])
    wide = np.tile(np.random.default_rng(1).normal(scale=0.4, size=(NS, 3)), (T, 1, 1))
    plans = {}
    for robust in (False, True):
        for name, samples in (("narrow", None), ("wide", wide)):
            c = _controller(robust=robust)
            nbr = _forecast([0.0, 0.0, 0.0], samples=samples)
            x = x0
            for _ in range(8):
                r = c.step(PeriodProblem(x, goal, [nbr], THETA, ALPHA, DMIN))
                x = r.states[1]
            plans[robust, name] = r.states
            assert r.certified
            if robust:
                assert _exact_margin(r.states, nbr) >= -1e-6
            else:
                gaps = [point_distance(r.states[l + 1, :3], box((2, 2, 2))) for l in range(T)]
                assert min(gaps) >= DMIN - 1e-6
    np.testing.assert_array_equal(plans[False, "narrow"], plans[False, "wide"])
    assert np.abs(plans[True, "narrow"] - plans[True, "wide"]).max() > 1e-3


def test_replay_of_a_recorded_period_gives_the_same_plan():
    c = _controller(Quadrotor())
    x0, goal = _state(c, [-3.0, 0.2, 1.0]), _state(c, [6.0, 0.2, 1.0])
    nbr = _forecast([1.0, 0.0, 1.0])
    for _ in range(5):
        r = c.step(PeriodProblem(x0, goal, [nbr], THETA, ALPHA, DMIN))
        x0 = r.states[1]
    again = _controller(Quadrotor()).replan(r.record.params, r.record.initial_guess)
    assert again.status is r.status and again.solver_status == r.solver_status
    np.testing.assert_array_equal(again.inputs, r.inputs)


def test_a_shape_that_is_not_a_box_is_refused_with_a_clear_error():
    c = _controller()
    tetra = NeighbourForecast(
        np.zeros((T, 3)),
        np.array([[1.0, 1, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1], [1, 0, 0], [0, 1, 0]]),
        np.ones(6),
        np.zeros((T, NS, 3)),
        np.zeros((T, NS)),
    )
    with pytest.raises(ValueError, match="needs box shapes"):
        c.step(
            PeriodProblem(_state(c, [5, 5, 5]), _state(c, [6, 6, 6]), [tetra], THETA, ALPHA, DMIN)
        )


def test_a_robot_turned_by_whole_turns_plans_the_same_flight():
    """The heading is not wrapped in the state: a robot whose yaw is 2 pi (or -4 pi) further
    on flies the same plan as at 0, rather than being pulled back through the turns."""
    dynamics = Quadrotor()
    # A large budget: the plans are compared, and a loaded machine must not cut one short.
    controller = HalfspaceController(
        dynamics,
        MPCConfig(horizon=T, time_budget_s=10.0),
        SolverConfig(),
        n_neighbours=1,
        floor_z=0.3,
    )
    psi = dynamics.state_names.index("psi")
    goal = dynamics.hover_state(np.array([6.0, 2.0, 1.5]))
    far = _forecast(np.array([40.0, 40.0, 1.5]))
    plans = {}
    for turns in (0, 1, -2):
        controller.reset()
        x0 = dynamics.hover_state(np.array([0.0, 0.0, 1.5]), 0.3 + 2 * np.pi * turns)
        result = controller.step(PeriodProblem(x0, goal, [far], THETA, ALPHA, DMIN))
        assert result.status is SolveStatus.OK and result.certified
        plans[turns] = result.states
    for turns in (1, -2):
        np.testing.assert_allclose(plans[turns][:, :3], plans[0][:, :3], atol=1e-6)
        np.testing.assert_allclose(
            plans[turns][:, psi] - 2 * np.pi * turns, plans[0][:, psi], atol=1e-6
        )


def test_a_far_goal_is_pulled_at_no_more_than_twice_a_free_flight():
    controller = _controller()
    x0 = _state(controller, (0.0, 0.0, 1.0))
    reach = 2 * 2.0 * T * 0.1  # twice the flight at 2 m/s over the horizon
    near = _state(controller, (2.0, 2.0, 1.0))
    np.testing.assert_array_equal(controller._target(x0, near), near)
    far = _state(controller, (30.0, 40.0, 1.0))
    target = controller._target(x0, far)
    np.testing.assert_allclose(target[:3], np.array([3.0, 4.0, 0.0]) / 5 * reach + x0[:3])
    np.testing.assert_array_equal(target[3:], far[3:])


def _way(name, cost, accepted=True, blocked=False):
    """A stand-in for a checked candidate: what `_choose` reads of one."""
    return SimpleNamespace(name=name, cost=cost, accepted=accepted, blocked=blocked)


@pytest.mark.parametrize(
    ("ways", "chosen"),
    [
        ([], None),
        ([_way("committed", 1.0, accepted=False), _way("right", 0.5, accepted=False)], None),
        # The cheapest accepted way; a cheaper one that was not accepted does not count.
        ([_way("committed", 1.0), _way("right", 0.2, accepted=False), _way("left", 0.5)], "left"),
        ([_way("committed", 0.4, accepted=False), _way("left", 0.7)], "left"),
        # Blocked, or without an accepted committed way, a robot keeps right, at any cost.
        ([_way("committed", 1.0, blocked=True), _way("right", 3.0), _way("left", 0.1)], "right"),
        ([_way("committed", 1.0, accepted=False), _way("right", 3.0), _way("left", 0.1)], "right"),
        # Unblocked, another way replaces the committed one only when 5 % cheaper or more.
        ([_way("committed", 1.0), _way("right", 0.96), _way("left", 0.97)], "committed"),
        ([_way("committed", 1.0), _way("right", 0.99), _way("left", 0.95)], "left"),
        ([_way("committed", 1.0), _way("left", 0.5)], "left"),
        ([_way("committed", 1.0), _way("left", 2.0)], "committed"),
        # The margin is relative: 2.5 % cheaper keeps the committed way, 10 % replaces it.
        ([_way("committed", 2.0), _way("left", 1.95)], "committed"),
        ([_way("committed", 2.0), _way("left", 1.8)], "left"),
    ],
)
def test_the_choice_is_the_cheapest_accepted_way_kept_right_when_blocked(ways, chosen):
    choice = HalfspaceController._choose(ways)
    assert (choice.name if choice is not None else None) == chosen


def test_membership_and_the_lowest_value_match_numpy():
    rng = np.random.default_rng(3)
    for size, among in ((0, 3), (5, 0), (7, 4), (12, 12)):
        values = rng.integers(0, 6, size).astype(float)
        pool = rng.integers(0, 6, among).astype(float)
        np.testing.assert_array_equal(halfspace._member(values, pool), np.isin(values, pool))
        expected = values.min() if size else np.inf
        assert halfspace._lowest(values) == expected


@pytest.mark.parametrize(
    ("max_speed", "goal_x", "end_x", "stalled", "speed"),
    [
        # Half a free flight at 2 m/s over T = 10 steps of 0.1 s: 1 m of progress is enough.
        (2.0, 5.0, 0.99, True, 0.0),
        (2.0, 5.0, 1.0, False, 0.0),
        (2.0, 5.0, 2.5, False, 0.0),
        (2.0, 5.0, -0.5, True, 0.0),  # away from the goal
        (2.0, 1.5, 0.0, False, 0.0),  # the goal is at hand (1.5 m): never stalled
        (2.0, 1.51, 0.0, True, 0.0),
        # At 4 m/s half a free flight (2 m) is more than the 1.8 m to the goal: reaching the
        # goal is progress enough, 0.1 m short of it is not.
        (4.0, 1.8, 1.8, False, 0.0),
        (4.0, 1.8, 1.7, True, 0.0),
        # Only positions count: the robot's speed now is not progress.
        (2.0, 5.0, 0.99, True, 3.0),
    ],
)
def test_a_plan_is_stalled_when_it_gets_less_far_than_half_a_free_flight(
    max_speed, goal_x, end_x, stalled, speed
):
    c = HalfspaceController(
        DoubleIntegrator(dim=3, max_accel=3.0, max_speed=max_speed),
        MPCConfig(horizon=T, time_budget_s=BUDGET_S),
        SolverConfig(),
    )
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0])
    x0[c.dynamics.velocity_index.start + 1] = speed  # sideways
    end = c.dynamics.hover_state([end_x, 0.0, 1.0])
    goal = c.dynamics.hover_state([goal_x, 0.0, 1.0])
    assert c._stalled(x0, end, goal) is stalled


def test_what_a_period_reports_of_its_plan(monkeypatch):
    """The result's bookkeeping against what happened: a certified plan has no violation and
    its LQR gains; a period that brakes counts the braking QPs among its QPs and says how far
    its plan is from being certified; the braking law carries no gains (it is its own
    feedback)."""
    reported = count_daqp_solves(monkeypatch)
    c = _controller()
    free = c.step(
        PeriodProblem(_state(c, [0, 0, 0]), _state(c, [5, 0, 0]), [FAR], THETA, ALPHA, DMIN)
    )
    assert free.certified and free.max_violation == 0.0
    assert free.gains is not None and free.gains.shape == (T, c.dynamics.n_u, c.dynamics.n_x)
    reported.clear()
    x0, goal = _state(c, [0, 0, 0], [1.0, 0, 0]), _state(c, [5, 0, 0])
    trapped = _forecast([0.0, 0.0, 0.0], size=(40.0, 40.0, 40.0))
    braked = _controller().step(PeriodProblem(x0, goal, [trapped], THETA, ALPHA, DMIN))
    assert braked.solver_status == "fallback:brake" and braked.qps == len(reported) >= 2
    inflated = InflatedForecasts.from_forecasts([trapped], THETA, ALPHA, DMIN, Mode.DRCVAR, T)
    worst = -certify(braked.states[1:, :3], inflated).slack.min()
    assert braked.max_violation == pytest.approx(worst, rel=1e-6)
    law = _controller(time_budget_s=1e-9).step(
        PeriodProblem(x0, goal, [trapped], THETA, ALPHA, DMIN)
    )
    assert law.solver_status.startswith("fallback:brake-input") and law.gains is None


@pytest.mark.parametrize(("far", "kept"), [(13, None), (14, (3, 1, 2))])
def test_the_record_keeps_every_neighbour_up_to_the_cap_and_the_near_ones_beyond(far, kept):
    """3 near neighbours and `far` far ones against the cap of 16: all of them while 16 or
    fewer, the near ones only beyond."""
    c = _controller()
    assert c.solver_config.max_neighbours == 16
    problem = SimpleNamespace(near_index=(3, 1, 2), far=list(range(far)))
    assert c._kept(problem) == kept


def test_the_ways_round_are_the_reference_pushed_sideways_growing_along_the_horizon():
    """committed: the reference's own positions; right and left: pushed by guide_offset_m times
    l / (T - 1) at step l, horizontally square to the way to the goal (right of it for right,
    whatever the goal's height); straight up or down, sideways along y."""
    c = _controller()
    offset = c.solver_config.guide_offset_m
    states = np.zeros((T + 1, c.dynamics.n_x))
    states[1:, :3] = np.linspace([1.0, 0.0, 0.5], [4.0, 0.0, 0.5], T)
    x0, goal = _state(c, [0.0, 0.0, 0.0]), _state(c, [3.0, 0.0, 4.0])  # +x, and climbing
    np.testing.assert_array_equal(c._guides("committed", states, x0, goal), states[1:, :3])
    ramp = np.arange(T)[:, None] / (T - 1)
    right = c._guides("right", states, x0, goal)
    left = c._guides("left", states, x0, goal)
    np.testing.assert_allclose(right, states[1:, :3] + offset * ramp * [0.0, -1.0, 0.0])
    np.testing.assert_allclose(left, states[1:, :3] + offset * ramp * [0.0, 1.0, 0.0])
    up = _state(c, [0.0, 0.0, 5.0])
    np.testing.assert_allclose(
        c._guides("left", states, x0, up), states[1:, :3] + offset * ramp * [0.0, 1.0, 0.0]
    )
    near = _state(c, [0.3, 0.4, 5.0])  # 0.5 m away horizontally: left is (-0.8, 0.6)
    np.testing.assert_allclose(
        c._guides("left", states, x0, near), states[1:, :3] + offset * ramp * [-0.8, 0.6, 0.0]
    )


def test_a_plan_s_cost_is_the_qp_s_objective_on_its_rollout():
    """sum_l (x_l - goal)^T Q (x_l - goal) over l = 1..T, plus (u - hover)^T R (u - hover) over
    the inputs, plus w_T ||v_T||^2, plus the bound penalty times how far the states leave their
    bounds (here a speed bound, by 0.5 m/s above at one step and 0.25 m/s below at another), on
    the quadrotor, whose hover input is not zero."""
    c = _controller(Quadrotor())
    rng = np.random.default_rng(3)
    nx, nu = c.dynamics.n_x, c.dynamics.n_u
    states = rng.normal(scale=0.1, size=(T + 1, nx))
    states[4, 3] = c.dynamics.x_ub[3] + 0.5
    states[6, 4] = c.dynamics.x_lb[4] - 0.25
    inputs = c._hover + rng.normal(size=(T, nu))
    assert c._hover[0] > 1.0  # the thrust that holds it up [N]
    goal = _state(c, [2.0, -1.0, 0.5])
    Q, R = np.diag(c._q), np.diag(c._r)
    expected = sum((x - goal) @ Q @ (x - goal) for x in states[1:])
    expected += sum((u - c._hover) @ R @ (u - c._hover) for u in inputs)
    expected += c.config.terminal_velocity_weight * float(states[-1, 3:6] @ states[-1, 3:6])
    expected += c.config.state_bound_penalty * 0.75
    policy = Policy(inputs, states, np.zeros((T, nu, nx)))
    assert c._cost(policy, goal) == pytest.approx(expected, rel=1e-12)


def test_a_period_among_more_neighbours_than_the_cap_records_the_near_ones_only():
    """Past `solver.max_neighbours` (16) neighbours the record keeps the near ones' data only
    (`full_neighbours`, here none near); up to it, everyone's (None)."""

    c = _controller(n_neighbours=17)
    x0, goal = _state(c, [0, 0, 0]), _state(c, [5, 0, 0])
    crowd = [_forecast([60.0 + 5 * k, 60.0, 0.0]) for k in range(17)]
    r = c.step(PeriodProblem(x0, goal, crowd, THETA, ALPHA, DMIN))
    assert r.certified and r.full_neighbours == ()
    few = _controller(n_neighbours=16).step(PeriodProblem(x0, goal, crowd[:16], THETA, ALPHA, DMIN))
    assert few.full_neighbours is None


def test_a_half_space_the_reference_already_meets_is_kept_untightened():
    """`_relaxed(need, tightening)`: where the reference meets a row to within the tightening
    (need <= tightening, the bound included), the QP's change may be as small as 0 (need
    0) or move back by what the reference has to spare (need < 0); elsewhere the row keeps
    its full need, tightening included."""
    tightening = 0.01
    need = np.array([-0.5, 0.0, 0.004, tightening, 0.02, 1.5])
    np.testing.assert_array_equal(
        halfspace._relaxed(need, tightening), [-0.5, 0.0, 0.0, 0.0, 0.02, 1.5]
    )


def test_each_way_round_asks_its_qps_for_what_it_is(monkeypatch):
    """What `_candidate` hands the QP (a stand-in `_solve` that records its calls): the
    committed way no pull and no retry; a side way its guides as the pull and, when its normals
    cannot be met, one retry with the committed normals; a rollout that is not accepted, up to
    `_SQP_STEPS` more QPs, each forced to keep the rows the last one missed, then counted as
    rejected by its reason."""
    c = _controller()
    x0, goal = _state(c, [-3.0, 0.0, 0.0], [1.5, 0, 0]), _state(c, [6.0, 0.0, 0.0])
    seen = {}
    solve = HalfspaceController._solve

    def first(self, name, period, *args, **kwargs):
        seen.setdefault("period", period)
        return solve(self, name, period, *args, **kwargs)

    monkeypatch.setattr(HalfspaceController, "_solve", first)
    c.step(PeriodProblem(x0, goal, [_forecast([0.0, 0.0, 0.0])], THETA, ALPHA, DMIN))
    period = dataclasses.replace(seen["period"], deadline=np.inf)  # no budget in the way
    lin, gains = c._model_along(period.reference, period.failures)
    calls, answer = [], []

    def fake(self, name, period, goal, reference, lin, gains, normals, pull, force=None, **kw):
        calls.append(SimpleNamespace(name=name, normals=normals, pull=pull, force=force))
        return answer[0] if answer else None

    monkeypatch.setattr(HalfspaceController, "_solve", fake)
    committed_normals = period.inflated.directions(period.reference.states[1:, :3])
    assert c._candidate("committed", period, lin, gains) == (None, 1)
    assert calls[0].pull is None and calls[0].force is None
    np.testing.assert_allclose(calls[0].normals, committed_normals)
    calls.clear()
    assert c._candidate("right", period, lin, gains) == (None, 2)
    guides = c._guides("right", period.reference.states, period.problem.x0, period.problem.goal)
    np.testing.assert_allclose(calls[0].pull, guides)
    np.testing.assert_allclose(calls[0].normals, period.inflated.directions(guides))
    np.testing.assert_allclose(calls[1].normals, committed_normals)
    np.testing.assert_allclose(calls[1].pull, guides)
    calls.clear()
    missed = np.zeros((1, T), bool)
    missed[0, 3] = True
    answer.append(
        SimpleNamespace(accepted=False, policy=period.reference, missed=missed, rejection="bounds")
    )
    before = period.failures["rejected:bounds"]
    assert c._candidate("right", period, lin, gains) == (None, 1 + halfspace._SQP_STEPS)
    assert all(call.force is missed for call in calls[1:]) and calls[0].force is None
    assert all(call.pull is calls[0].pull for call in calls)
    assert period.failures["rejected:bounds"] == before + 1
    c._candidate("committed", period, lin, gains)
    assert period.failures["rejected:bounds"] == before + 2


def test_a_period_with_another_number_of_neighbours_than_its_slots_is_refused():
    c = _controller(n_neighbours=1)
    x0 = _state(c, [0, 0, 0])
    with pytest.raises(ValueError, match=r"expected 1 neighbours, got 2"):
        c.step(PeriodProblem(x0, x0, [FAR, FAR], THETA, ALPHA, DMIN))


def test_a_periods_solve_time_is_how_long_its_step_took(clock):
    """On a clock at 1000 s that moves only by its readings: the period's solve time is the
    time between its step's first and last reading, a few microseconds."""
    clock.now = 1000.0
    c = _controller()
    x0, goal = _state(c, [0, 0, 0]), _state(c, [5, 0, 0])
    before = clock.now
    r = c.step(PeriodProblem(x0, goal, [FAR], THETA, ALPHA, DMIN))
    assert 0.0 < r.solve_time_s <= clock.now - before < 0.1


def test_a_reciprocal_basis_is_refused_unknown_or_without_the_robots_size():
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    mpc, solver = MPCConfig(horizon=T), SolverConfig()
    with pytest.raises(ValueError, match=r"^reciprocal: must be one of .*'velocities'"):
        HalfspaceController(dyn, mpc, solver, own_size=np.ones(3), reciprocal="velocities")
    with pytest.raises(ValueError, match=r"^own_size: the reciprocal half-spaces need"):
        HalfspaceController(dyn, mpc, solver, reciprocal="positions")
