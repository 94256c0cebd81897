"""The halfspace controller when things go wrong: the floor in every braking branch, plans that
leave the bounds, numerical failures, the time budget, far neighbours, and a run that fails."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import StillClock, count_daqp_solves, far_crossing, wait_for_journal_segments
from riskmpc.cli import app
from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints import NeighbourForecast
from riskmpc.control import halfspace
from riskmpc.control.halfspace import HalfspaceController, Policy
from riskmpc.control.halfspace_problem import HalfspaceProblem
from riskmpc.control.protocol import PeriodProblem
from riskmpc.control.reciprocal import reciprocal_halfspaces
from riskmpc.dynamics import FIREFLY, DoubleIntegrator, Quadrotor, simulate_zoh
from riskmpc.dynamics.base import GUARD_HOLD_S, stopping_height
from riskmpc.geometry import box
from riskmpc.geometry.inflated import project_inflated
from riskmpc.records.journal import JOURNAL_DIR
from riskmpc.solvers.qp import DaqpQP
from riskmpc.types import SolveStatus

T, NS = 10, 4
# A budget no period here comes near, so that a loaded machine (a mutation run) cuts none;
# the tests of the budget set their own.
BUDGET_S = 10.0
ALPHA, THETA, DMIN = 0.1, 1e-3, 0.3
FLOOR = 0.3  # z_floor + clearance
CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


def _quadrotor(**mpc) -> HalfspaceController:
    return HalfspaceController(
        Quadrotor(FIREFLY),
        MPCConfig(horizon=T, **{"time_budget_s": BUDGET_S, **mpc}),
        SolverConfig(),
        floor_z=FLOOR,
    )


def _forecast(centers, size=(1.0, 1.0, 1.0), spread=0.05, seed=0):
    shape = box(size)
    rng = np.random.default_rng(seed)
    centers = np.asarray(centers, float).reshape(-1, 3)
    centers = np.repeat(centers, T // len(centers), axis=0) if len(centers) < T else centers
    return NeighbourForecast(
        centers,
        shape.A,
        shape.b,
        np.tile(rng.normal(scale=spread, size=(NS, 3)), (T, 1, 1)),
        np.full((T, NS), 1.0 / NS),
    )


def _fly(controller, x, neighbour_at, periods):
    """Closed loop on the 1 ms plant; the lowest height at any plant step and the statuses."""
    dyn, lowest, texts = controller.dynamics, np.inf, []
    goal = dyn.hover_state([0.0, 0.0, 0.5])
    for k in range(periods):
        r = controller.step(PeriodProblem(x, goal, [neighbour_at(k)], THETA, ALPHA, DMIN))
        texts.append(r.solver_status)
        trajectory = simulate_zoh(dyn, x, r.command, 0.1, 1e-3)
        lowest = min(lowest, float(trajectory[:, 2].min()))
        x = trajectory[-1]
    return lowest, texts


def _pressing_down(k):
    """A neighbour coming down on the robot from above and the side, then staying there."""
    z = max(1.45 - 0.1 * k, 0.95)
    x = max(0.9 - 0.05 * k, 0.6)
    return _forecast([[x, 0.0, z - 0.1 * l] for l in range(T)])


def test_a_robot_pressed_down_by_a_neighbour_never_brakes_through_the_floor():
    """The braking QP keeps the floor as a hard bound (its paper's rows are soft)."""
    c = _quadrotor()
    x0 = c.dynamics.hover_state([0.0, 0.0, 0.6])
    lowest, texts = _fly(c, x0, _pressing_down, 25)
    assert "fallback:brake" in texts  # the braking QP did the work
    assert lowest >= FLOOR - 0.01


def test_the_braking_law_never_descends_through_the_floor():
    """No time for any QP: the model's braking law, from a fast descent, stops above it."""
    c = _quadrotor(time_budget_s=1e-9)
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.2])
    x0[5] = -2.5  # falling at 2.5 m/s
    lowest, texts = _fly(c, x0, _pressing_down, 25)
    assert set(texts) == {"fallback:brake-input (time budget)"}
    assert lowest >= FLOOR - 0.01
    # Without the floor, the same law falls through it.
    free = HalfspaceController(
        Quadrotor(FIREFLY), MPCConfig(horizon=T, time_budget_s=1e-9), SolverConfig()
    )
    assert _fly(free, x0, _pressing_down, 25)[0] < FLOOR - 0.1


def _gap_to_box(points, center, size):
    """Distance from each point to an axis-aligned box [m] (by hand: the clipped offsets)."""
    outside = np.maximum(np.abs(np.asarray(points) - center) - np.asarray(size) / 2, 0.0)
    return np.linalg.norm(outside, axis=1)


@pytest.mark.parametrize(
    ("speed_y", "branch"),
    [(1.0, "fallback:brake"), (0.0, "fallback:brake-soft")],
)
def test_a_braking_plan_never_trades_a_static_obstacle_for_a_neighbour(speed_y, branch):
    """A robot inside a paired neighbour's shape, whose nearest way out (+y) ends in a static
    obstacle's margin: it may stay inside the neighbour's shape (the neighbour keeps to its
    reciprocal side), never enter the obstacle's. Before, both braking QPs softened the
    obstacle's rows like the neighbour's and came within 0.16 m and 0.20 m of it."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    wall_center, wall_size = np.array([0.0, 1.2, 0.0]), (1.0, 1.0, 1.0)
    wall = NeighbourForecast(  # an obstacle: no samples (the margin is d_min), no plan
        np.tile(wall_center, (T, 1)),
        box(wall_size).A,
        box(wall_size).b,
        np.zeros((T, NS, 3)),
        np.zeros((T, NS)),
    )
    slab = _forecast([[0.0, -0.8, 0.0]], size=(20.0, 2.0, 20.0))  # faces at y = -1.8, 0.2
    slab = NeighbourForecast(slab.centers, slab.A, slab.b, slab.samples, slab.weights, slab.centers)
    c = HalfspaceController(
        dyn,
        MPCConfig(horizon=T, time_budget_s=BUDGET_S),
        SolverConfig(),
        obstacles=(wall,),
        own_size=np.zeros(3),
        reciprocal="positions",
    )
    x0 = dyn.hover_state(np.zeros(3))
    x0[4] = speed_y
    r = c.step(PeriodProblem(x0, dyn.hover_state(np.zeros(3)), [slab], THETA, ALPHA, DMIN))
    assert r.solver_status == branch and not r.certified
    gaps = _gap_to_box(r.states[1:, :3], wall_center, wall_size)
    assert gaps.min() >= DMIN - 1e-6
    # ... and it still gets as far out of the neighbour's shape as the obstacle lets it.
    assert r.states[1:, 1].max() == pytest.approx(0.4 - SolverConfig().tightening_m, abs=0.02)


@pytest.mark.parametrize("face_x", [0.9, 0.8])
def test_with_no_time_for_a_qp_the_braking_law_never_carries_a_robot_into_an_obstacle(face_x):
    """A robot at 1.8 m/s towards a wall 0.9 m (0.8 m) ahead, beside a robot without a plan that
    both its plans come too close to, with no time for a QP. Its committed plan brakes at full
    deceleration and stops 0.54 m on, clear of the wall's margin (0.04 m inside it); the braking
    law (a = -v / tau, clipped) would carry it 0.75 m on within the horizon, deeper in. Before,
    the law was applied, whatever it hit."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    wall_center, wall_size = np.array([face_x + 0.5, 0.0, 0.0]), (1.0, 1.0, 1.0)
    wall = NeighbourForecast(
        np.tile(wall_center, (T, 1)),
        box(wall_size).A,
        box(wall_size).b,
        np.zeros((T, NS, 3)),
        np.zeros((T, NS)),
    )
    beside = _forecast([[0.5, -0.6, 0.0]])  # its face at y = -0.1: closer than d_min
    c = HalfspaceController(
        dyn,
        MPCConfig(horizon=T, time_budget_s=1e-9),
        SolverConfig(),
        obstacles=(wall,),
        own_size=np.zeros(3),
    )
    x0 = dyn.hover_state(np.zeros(3))
    x0[3] = 1.8
    # The plan committed a period ago, 0.18 m back: on for 0.1 s, then -3 m/s^2 for 0.6 s, then
    # at rest (dt = 0.1 s, zero gains).
    inputs = np.zeros((T, 3))
    inputs[1:7, 0] = -3.0
    states = [x0 - [0.18, 0, 0, 0, 0, 0]]
    for u in inputs:
        x = states[-1]
        states.append(np.concatenate([x[:3] + 0.1 * x[3:] + 0.005 * u, x[3:] + 0.1 * u]))
    c.restore((Policy(inputs, np.array(states), np.zeros((T, 3, 6))), 0, None))
    # The braking law by hand, on the same steps: where it would have taken the robot.
    x, law = x0.copy(), []
    for _ in range(T):
        v = x[3:]
        a = np.clip(-v / dyn.brake_time_s, -3.0, 3.0)
        x = np.concatenate([x[:3] + 0.1 * v + 0.005 * a, v + 0.1 * a])
        law.append(x[:3])
    law_gap = _gap_to_box(law, wall_center, wall_size).min()
    assert law_gap < DMIN - 0.1

    r = c.step(PeriodProblem(x0, dyn.hover_state([5.0, 0.0, 0.0]), [beside], THETA, ALPHA, DMIN))
    assert r.solver_status == "fallback:committed-last (time budget)" and not r.certified
    gap = _gap_to_box(r.states[1:, :3], wall_center, wall_size).min()
    assert gap == pytest.approx(face_x - 0.54, abs=1e-6) and gap > law_gap + 0.1
    np.testing.assert_allclose(r.command, [-3.0, 0.0, 0.0], atol=1e-9)


def _di_towards_wall(x_speed: float):
    """A double integrator at x_speed m/s along +x towards a wall whose face is 0.9 m ahead,
    with no time for a QP: (controller, x0, wall centre, wall size)."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    center, size = np.array([1.4, 0.0, 0.0]), (1.0, 1.0, 1.0)
    wall = NeighbourForecast(
        np.tile(center, (T, 1)), box(size).A, box(size).b, np.zeros((T, NS, 3)), np.zeros((T, NS))
    )
    c = HalfspaceController(
        dyn, MPCConfig(horizon=T, time_budget_s=1e-9), SolverConfig(), obstacles=(wall,)
    )
    x0 = dyn.hover_state(np.zeros(3))
    x0[3] = x_speed
    return c, x0, center, size


def _velocity_loop(x0, target, gain=2.0):
    """The double integrator's velocity loop a = clip(-gain (v - v*), +-3) by hand (the braking
    law's gain: 1 / 0.5 s), exact over each 0.1 s step: the positions after each step, (T, 3)."""
    x, out = np.asarray(x0, float).copy(), []
    for _ in range(T):
        v = x[3:]
        a = np.clip(-gain * (v - target), -3.0, 3.0)
        x = np.concatenate([x[:3] + 0.1 * v + 0.005 * a, v + 0.1 * a])
        out.append(x[:3])
    return np.array(out)


def test_where_the_braking_law_enters_an_obstacles_margin_the_robot_backs_off_it():
    """No plan and no time for a QP, at 1.8 m/s towards a wall 0.9 m ahead: the braking law
    would carry the robot 0.75 m on, 0.15 m inside the wall's margin. The escape law (the same
    velocity loop at 4/s, towards 0.5 m/s away from the wall) brakes at full deceleration and
    backs off, so it never comes within d_min; before, the law was applied."""
    c, x0, center, size = _di_towards_wall(1.8)
    law = _velocity_loop(x0, np.zeros(3))
    escape = _velocity_loop(x0, np.array([-0.5, 0.0, 0.0]), gain=4.0)
    assert _gap_to_box(law, center, size).min() < DMIN - 0.1
    r = c.step(PeriodProblem(x0, c.dynamics.hover_state([0.0, 0.0, 0.0]), [], THETA, ALPHA, DMIN))
    assert r.solver_status == "fallback:escape-input (time budget)" and r.gains is None
    np.testing.assert_allclose(r.states[1:, :3], escape, atol=1e-9)
    assert _gap_to_box(r.states[1:, :3], center, size).min() >= DMIN


def test_a_quadrotor_on_the_braking_law_towards_a_pillar_backs_off_instead_of_entering_it():
    """The Firefly model on the 1 ms plant at 1 m/s towards a 0.5 m pillar 0.5 m ahead, never a
    QP: on the braking law alone its centre enters the pillar; the chain, which takes the escape
    law where the law comes inside the pillar's margin, keeps out of it (not yet at d_min: the
    loop's tilt cap, 2.5 m/s^2, limits how hard it brakes)."""
    center, size = np.array([0.75, 0.0, 3.0]), (0.5, 0.5, 6.0)
    pillar = NeighbourForecast(
        np.tile(center, (T, 1)), box(size).A, box(size).b, np.zeros((T, NS, 3)), np.zeros((T, NS))
    )
    c = HalfspaceController(
        Quadrotor(FIREFLY),
        MPCConfig(horizon=T, time_budget_s=1e-9),
        SolverConfig(),
        floor_z=FLOOR,
        obstacles=(pillar,),
    )
    dyn = c.dynamics
    x0 = dyn.hover_state([0.0, 0.0, 1.5])
    x0[3] = 1.0
    goal = dyn.hover_state([0.0, 0.0, 1.5])
    closest, texts = {}, set()
    for chain in (False, True):
        x, gaps = x0.copy(), []
        for _ in range(25):
            if chain:
                r = c.step(PeriodProblem(x, goal, [], THETA, ALPHA, DMIN))
                u = r.command
                texts.add(r.solver_status)
            else:
                u = dyn.brake_input(x, floor_z=FLOOR)
            trajectory = simulate_zoh(dyn, x, u, 0.1, 1e-3)
            gaps.append(_gap_to_box(trajectory[:, :3], center, size).min())
            x = trajectory[-1]
        closest[chain] = min(gaps)
    assert closest[False] == 0.0  # the law: its centre inside the pillar
    assert closest[True] > 0.1 and "fallback:escape-input (time budget)" in texts


def test_the_braking_law_stays_the_last_resort_where_it_keeps_clear():
    """The same, at 1.0 m/s: the law stops about 0.5 m on, clear of the margin, and is applied."""
    c, x0, center, size = _di_towards_wall(1.0)
    assert _gap_to_box(_velocity_loop(x0, np.zeros(3)), center, size).min() >= DMIN
    r = c.step(PeriodProblem(x0, c.dynamics.hover_state([0.0, 0.0, 0.0]), [], THETA, ALPHA, DMIN))
    assert r.solver_status == "fallback:brake-input (time budget)"


def _hovering_plan():
    """A robot hovering at 1 m with a goal 3 m ahead, one far neighbour, and the plan it
    committed: (dynamics, x0, goal, neighbour, committed policy, shared plan)."""
    c = _quadrotor()
    dyn = c.dynamics
    x0, goal = dyn.hover_state([0.0, 0.0, 1.0]), dyn.hover_state([3.0, 0.0, 1.0])
    far = _forecast([[40.0, 40.0, 1.0]])
    c.step(PeriodProblem(x0, goal, [far], THETA, ALPHA, DMIN))
    committed, _, shared = c.snapshot()
    return dyn, x0, goal, far, committed, shared


def test_a_continued_plan_that_leaves_the_floor_is_not_applied():
    dyn, x0, goal, far, committed, shared = _hovering_plan()
    # The same plan, but diving: its states sink to 1 m under the floor.
    states = committed.states.copy()
    states[:, 2] = np.linspace(1.0, -1.0, T + 1)
    diving = Policy(committed.inputs, states, committed.gains)
    broke = _quadrotor(time_budget_s=1e-9)
    broke.restore((diving, 0, shared))
    r = broke.step(PeriodProblem(x0, goal, [far], THETA, ALPHA, DMIN))
    assert r.solver_status.startswith("fallback:brake-input")
    assert r.failures["bounds:floor"] >= 1
    np.testing.assert_allclose(r.command, dyn.brake_input(x0, floor_z=FLOOR))


def test_the_stopping_height_is_the_depth_a_late_climb_sinks():
    """Integrated, not from the formula: a descent at v held for GUARD_HOLD_S, then the
    braking law's climb, sinks by exactly `stopping_height(v)` before it turns."""
    dyn = DoubleIntegrator()
    climb = dyn.brake_climb_accel
    for v in (0.5, 1.5, 3.0):
        x = np.array([0.0, 0.0, 2.0, 0.0, 0.0, -v])
        coast = simulate_zoh(dyn, x, np.zeros(3), GUARD_HOLD_S, 1e-4)
        turn = v / climb  # the climb's duration until v_z = 0 [s]
        up = simulate_zoh(dyn, coast[-1], np.array([0.0, 0.0, climb]), turn, turn / 1000)
        lowest = min(coast[:, 2].min(), up[:, 2].min())
        assert 2.0 - lowest == pytest.approx(float(stopping_height(-v, climb)), abs=1e-9)
    assert float(stopping_height(0.7, climb)) == 0.0  # rising: nothing to stop


def test_a_plan_that_dives_to_pull_up_late_is_not_applied():
    """Above the floor at every instant, but descending faster than the braking law could
    still stop above it: refused in every branch that would continue it."""
    dyn, x0, goal, far, committed, shared = _hovering_plan()
    steps = np.arange(1, T + 1)
    for drop, accepted in ((0.2, False), (0.1, True)):
        # A reference that sinks `drop` per period for two periods; continued from x0 through
        # the model (LQR tracking), it sinks to 0.57 m at 1.96 m/s, which needs 0.65 m of
        # height above the floor bound to stop (0.72 m at 1.36 m/s for drop = 0.1 is enough).
        states = committed.states.copy()
        states[1:, 2] = np.maximum(1.0 - drop * steps, 1.0 - 2 * drop)
        states[1:, 5] = np.where(steps <= 2, -drop / 0.1, 0.0)
        broke = _quadrotor(time_budget_s=1e-9)
        broke.restore((Policy(committed.inputs, states, committed.gains), 0, shared))
        r = broke.step(PeriodProblem(x0, goal, [far], THETA, ALPHA, DMIN))
        assert r.solver_status.startswith("fallback:shifted") is accepted
        # The floor is checked first and would say "floor": it alone would not refuse it.
        assert r.failures == ({} if accepted else {"bounds:descent": 1})


def test_a_linearisation_that_diverges_is_counted_and_handled(monkeypatch):
    c = _quadrotor()
    x0, goal = c.dynamics.hover_state([0.0, 0.0, 1.0]), c.dynamics.hover_state([3.0, 0.0, 1.0])
    blown = lambda policy: (np.full((T, 12, 12), np.inf), np.full((T, 12, 4), np.inf))  # noqa: E731
    monkeypatch.setattr(c, "_linearisation", blown)
    r = c.step(PeriodProblem(x0, goal, [_forecast([[40.0, 40.0, 1.0]])], THETA, ALPHA, DMIN))
    assert r.failures == {"linearisation": 1} and r.qps == 0
    assert r.status is SolveStatus.FALLBACK_BRAKE and np.all(np.isfinite(r.command))


@pytest.mark.parametrize("stage", ["linearisation", "lqr"])
def test_a_model_that_diverges_is_counted_once_more_by_its_stage(stage, monkeypatch):
    """`_model_along` on a reference: a linearisation, or LQR gains, that are not finite give
    no model, counted under the stage's name, added to what the period counted before."""
    c = _quadrotor()
    reference = c.brake_rollout(c.dynamics.hover_state([0.0, 0.0, 1.0]))
    if stage == "linearisation":
        blown = lambda policy: (np.full((T, 12, 12), np.inf), np.full((T, 12, 4), np.inf))  # noqa: E731
        monkeypatch.setattr(c, "_linearisation", blown)
    else:
        monkeypatch.setattr(c, "_lqr", lambda lin: np.full((T, 4, 12), np.nan))
    failures = Counter({stage: 2})
    assert c._model_along(reference, failures) == (None, None)
    assert failures == {stage: 3}


class _SlowFailingQP(DaqpQP):
    """A QP that fails by its time limit after `delay_s` (on `clock`)."""

    def __init__(self, delay_s: float, clock: StillClock) -> None:
        super().__init__()
        self.delay_s, self.calls, self.clock = delay_s, 0, clock
        self.last_failure = "time_limit"

    def solve(self, *args, **kwargs):
        self.calls += 1
        self.clock.sleep(self.delay_s)
        return None


def test_nothing_starts_after_the_time_budget(clock):
    """A QP slower than the budget (and failing): it is the period's only QP (no other way
    round, no braking QP), and the record says the budget cut the period short."""
    c = HalfspaceController(
        DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0),
        MPCConfig(horizon=T, time_budget_s=0.2),
        SolverConfig(),
    )
    c._qp = slow = _SlowFailingQP(0.3, clock)
    x0, goal = c.dynamics.hover_state([0, 0, 1.0]), c.dynamics.hover_state([5, 0, 1.0])
    blocking = _forecast([[2.5, 0.0, 1.0]], size=(1.0, 1.0, 1.0))
    r = c.step(PeriodProblem(x0, goal, [blocking], THETA, ALPHA, DMIN))
    assert slow.calls == 1 and r.qps == 1 and r.failures == {"qp:time_limit": 1}
    assert r.budget_cut and r.solver_status == "fallback:brake-input (time budget)"


class _SlowQP(DaqpQP):
    """DAQP, every solve `delay_s` slower (on `clock`): a loaded machine."""

    def __init__(self, delay_s: float, clock: StillClock) -> None:
        super().__init__()
        self.delay_s, self.calls, self.clock = delay_s, 0, clock

    def solve(self, *args, **kwargs):
        self.calls += 1
        self.clock.sleep(self.delay_s)
        return super().solve(*args, **kwargs)


@pytest.mark.parametrize(
    ("share", "branch"), [(0.25, "fallback:brake"), (0.0, "fallback:brake-input")]
)
def test_the_candidates_leave_the_fallback_its_share_of_the_budget(share, branch, clock):
    """A robot inside a neighbour's shape, whose candidates all fail, on a machine where a QP
    takes 50 ms, with a 200 ms budget. The candidates may not start a QP in the last quarter,
    so the braking QP still runs (its plan keeps the robot's way out). Without that reserve the
    candidates use up the budget and only the braking law is left."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    slab = _forecast([[0.0, -0.8, 0.0]], size=(20.0, 2.0, 20.0))
    slab = NeighbourForecast(slab.centers, slab.A, slab.b, slab.samples, slab.weights, slab.centers)
    mpc = MPCConfig(horizon=T, time_budget_s=0.2, fallback_share=share)
    c = HalfspaceController(dyn, mpc, SolverConfig(), own_size=np.zeros(3), reciprocal="positions")
    c._qp = slow = _SlowQP(0.05, clock)
    x0 = dyn.hover_state(np.zeros(3))
    x0[4] = 1.0
    r = c.step(PeriodProblem(x0, dyn.hover_state(np.zeros(3)), [slab], THETA, ALPHA, DMIN))
    assert r.solver_status == f"{branch} (time budget)" and r.budget_cut
    # The candidates' QPs, all failed: the robot is inside the slab's shape at every step.
    assert r.failures.get("qp:infeasible") == (3 if share else 4)
    assert slow.calls == 4  # ... and the braking QP in the reserve, or a fourth candidate QP
    # The period's longest QP, the hard budget's yardstick, is one of its slowed QPs.
    assert 0.05 <= r.qp_time_max_s <= r.solve_time_s


def test_the_braking_qps_leave_the_last_resort_its_time(clock):
    """As above, with the reserve: had the braking law (with its checks) been measured to take
    longer than the whole budget, no braking QP starts, and the law is applied at once."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    slab = _forecast([[0.0, -0.8, 0.0]], size=(20.0, 2.0, 20.0))
    slab = NeighbourForecast(slab.centers, slab.A, slab.b, slab.samples, slab.weights, slab.centers)
    mpc = MPCConfig(horizon=T, time_budget_s=0.2, fallback_share=0.25)
    c = HalfspaceController(dyn, mpc, SolverConfig(), own_size=np.zeros(3), reciprocal="positions")
    c._qp = slow = _SlowQP(0.05, clock)
    c._last_resort.seconds = 1.0
    x0 = dyn.hover_state(np.zeros(3))
    x0[4] = 1.0
    r = c.step(PeriodProblem(x0, dyn.hover_state(np.zeros(3)), [slab], THETA, ALPHA, DMIN))
    assert r.solver_status == "fallback:brake-input (time budget)" and r.budget_cut
    assert slow.calls == 3  # the candidates' QPs only


def test_no_qp_starts_without_time_for_its_set_up_and_checks(clock):
    """A QP whose set-up and checks were measured to take longer than the budget left would
    end the period more than one QP late: none starts, and the budget is said to have cut it."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    mpc = MPCConfig(horizon=T, time_budget_s=0.2)
    c = HalfspaceController(dyn, mpc, SolverConfig())
    c._qp = slow = _SlowQP(0.0, clock)
    x0, goal = dyn.hover_state([0, 0, 1.0]), dyn.hover_state([5, 0, 1.0])
    c._before_qp.seconds = 0.5
    r = c.step(PeriodProblem(x0, goal, [_forecast([[2.5, 0.3, 1.0]])], THETA, ALPHA, DMIN))
    assert slow.calls == 0 and r.qps == 0
    assert r.budget_cut and r.solver_status.endswith("(time budget)")
    c.reset()
    c._before_qp.seconds = 1e-4  # with time for them, the same period solves QPs
    r = c.step(PeriodProblem(x0, goal, [_forecast([[2.5, 0.3, 1.0]])], THETA, ALPHA, DMIN))
    assert slow.calls > 0 and not r.budget_cut


def test_a_stage_whose_cost_kept_every_qp_from_starting_starts_again_periods_later(clock):
    """The estimate of a stage that did not run falls each period: a robot whose checks were
    once measured at more than its whole budget (no QP starts) plans certified again a few
    periods later, where an estimate that only a measurement can lower stranded it for good."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    c = HalfspaceController(dyn, MPCConfig(horizon=T, time_budget_s=0.2), SolverConfig())
    x0, goal = dyn.hover_state([0, 0, 1.0]), dyn.hover_state([5, 0, 1.0])
    c._after_qp.seconds = 0.5
    problem = PeriodProblem(x0, goal, [_forecast([[2.5, 3.0, 1.0]])], THETA, ALPHA, DMIN)
    results = [c.step(problem) for _ in range(20)]
    assert results[0].qps == 0 and results[0].solver_status.endswith("(time budget)")
    planned = [k for k, r in enumerate(results) if r.solver_status.startswith("certified:")]
    assert planned and 1 < planned[0] < 20  # once 0.5 s * 0.8^k is below the time left
    assert c._after_qp.seconds < 0.05  # measured again: the stage's real cost


def test_a_stage_cost_takes_a_longer_duration_at_once_and_a_shorter_one_slowly():
    from riskmpc.control.halfspace import _COST_MEMORY, _FIRST_COST_S, _Cost

    cost = _Cost()
    cost.idle()  # the first period: the first estimate
    assert cost.seconds == _FIRST_COST_S
    cost.add(0.004)
    assert cost.seconds == 0.004
    cost.add(0.001)
    assert cost.seconds == pytest.approx(_COST_MEMORY * 0.004 + (1 - _COST_MEMORY) * 0.001)
    cost.add(0.01)
    assert cost.seconds == 0.01
    cost.idle()  # it ran in the period before: kept
    assert cost.seconds == 0.01
    cost.idle()  # it did not: falls, to no less than the first estimate
    assert cost.seconds == pytest.approx(_COST_MEMORY * 0.01)
    for _ in range(50):
        cost.idle()
    assert cost.seconds == _FIRST_COST_S


class _LimitSpyQP(DaqpQP):
    """DAQP, recording the time limit of every solve."""

    def __init__(self) -> None:
        super().__init__()
        self.limits: list[float | None] = []

    def solve(self, *args, **kwargs):
        self.limits.append(args[8] if len(args) > 8 else kwargs.get("time_limit_s"))
        return super().solve(*args, **kwargs)


def test_a_qp_leaves_the_time_its_rollout_and_checks_take():
    """A QP's time limit is the time left less what its rollout and checks were measured to
    take, so that the period still ends about one QP after its budget."""
    mpc = MPCConfig(horizon=T, time_budget_s=0.2)
    c = HalfspaceController(
        DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0), mpc, SolverConfig()
    )
    c._qp = spy = _LimitSpyQP()
    c._after_qp.seconds = 0.1
    x0, goal = c.dynamics.hover_state([0, 0, 1.0]), c.dynamics.hover_state([5, 0, 1.0])
    c.step(PeriodProblem(x0, goal, [_forecast([[2.5, 0.3, 1.0]])], THETA, ALPHA, DMIN))
    assert spy.limits[0] is not None
    assert spy.limits[0] <= mpc.time_budget_s * (1 - mpc.fallback_share) - 0.1
    # Each QP's measured rollout and checks update the estimate (towards their real cost).
    assert c._after_qp.seconds < 0.1


def test_far_neighbours_get_no_rows_and_the_nearest_are_capped():
    c = HalfspaceController(
        DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0),
        MPCConfig(horizon=T, time_budget_s=BUDGET_S),
        SolverConfig(max_neighbours=2),
    )
    x0, goal = c.dynamics.hover_state([0, 0, 1.0]), c.dynamics.hover_state([5, 0, 1.0])
    neighbours = [
        _forecast([[3.0, 3.0, 1.0]], seed=1),
        _forecast([[60.0, 0.0, 1.0]], seed=2),  # beyond reach: far
        _forecast([[2.0, -2.5, 1.0]], seed=3),
        _forecast([[4.0, 5.0, 1.0]], seed=4),  # near, but beyond the cap of two
    ]
    r = c.step(PeriodProblem(x0, goal, neighbours, THETA, ALPHA, DMIN))
    assert r.active_neighbours == (2, 0)  # the two nearest, nearest first
    assert r.certified
    # Certified against every neighbour, by an exact projection (DAQP) for each one.
    for f in neighbours:
        for l in range(T):
            gap = project_inflated(
                r.states[l + 1, :3] - f.centers[l],
                box((1.0, 1.0, 1.0)),
                f.samples[l],
                f.weights[l] / ALPHA,
            ).distance
            assert gap >= DMIN + THETA / ALPHA - 1e-6


def test_a_run_that_fails_is_saved_up_to_the_failure_and_the_cli_says_so(tmp_path, monkeypatch):
    original = HalfspaceController._plan
    calls = {"n": 0}

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] == 11:  # agent a1 in period 5
            raise FloatingPointError("injected failure")
        return original(self, *args)

    monkeypatch.setattr(HalfspaceController, "_plan", failing)
    out = tmp_path / "run"
    done = CliRunner().invoke(
        app,
        [
            "run",
            str(CROSSING),
            "--out",
            str(out),
            "--no-progress",
            "--set",
            "model.kind=double_integrator",
        ],
    )
    assert done.exit_code == 1, done.output
    assert "injected failure" in done.output and "Traceback" not in done.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == "error"
    assert summary["error"] == "FloatingPointError: injected failure"
    steps = pd.read_parquet(out / "steps.parquet")
    # Five whole periods (0..4) for both agents, plus the state they reached.
    assert sorted(steps.groupby("agent")["step"].max()) == [5, 5]
    assert set(steps[steps["status"] != "final"]["step"]) == {0, 1, 2, 3, 4}
    for name in ("audit_a1.npz", "audit_a2.npz", "flight.mcap", "trajectory.png"):
        assert (out / name).is_file()


@pytest.mark.parametrize("setting", ["distributed", "decentralized"])
def test_the_summary_reports_failures_overruns_tilt_and_deadlocks(setting, tmp_path):
    out = tmp_path / "run"
    # A large budget, so that which candidates run (and what they fail on) is the load's no more.
    done = CliRunner().invoke(
        app,
        ["run", str(CROSSING), "--out", str(out), "--no-progress", "--setting", setting]
        + ["--set", "mpc.time_budget_s=10"],
    )
    assert done.exit_code == 0, done.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["time_to_all_goals_s"] == max(
        a["time_to_goal_s"] for a in summary["agents"].values()
    )
    assert summary["deadlocked_agents"] == 0
    # No numerical failure; the decentralized robots dive under each other, and a few of their
    # rollouts leave the descent envelope (and are planned again).
    assert set(summary["failures"]) <= {"bounds:descent"}
    assert summary["budget_overrun_max_ms"] >= 0.0
    steps = pd.read_parquet(out / "steps.parquet")
    planned = steps[steps.status != "final"]
    assert summary["qp_time_max_ms"] == pytest.approx(1e3 * planned.qp_time_max_s.max())
    assert 0 < planned.qp_time_max_s.min() and np.all(planned.qp_time_max_s <= planned.solve_time_s)
    budget = summary["scenario"]["mpc"]["time_budget_s"]
    over = planned.solve_time_s > budget + planned.qp_time_max_s
    assert summary["over_budget_plus_qp"] == int(over.sum())
    tilt = steps[["phi", "theta"]].abs().to_numpy().max()
    assert summary["max_tilt_rad"] >= tilt  # every plant step, not only the control instants
    for a in summary["agents"].values():
        assert 1.0 <= a["path_ratio"] < 1.2


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_run_stopped_by_a_signal_is_saved_up_to_then(sig, tmp_path):
    """`riskmpc run` stopped mid-run (SIGTERM, or Ctrl-C's SIGINT) writes every record up to
    the last whole period, with exit status "interrupted", and exits 130."""
    far = far_crossing(tmp_path, 1500.0)  # goals 3 km apart: more than a minute of wall time
    out = tmp_path / "run"
    command = [sys.executable, "-m", "riskmpc.cli", "run", str(far)]
    command += ["--out", str(out), "--set", "model.kind=double_integrator"]
    command += ["--set", "sim.t_final=1200", "--progress"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Past its imports and some periods: a fixed sleep was too short on a loaded machine.
        wait_for_journal_segments(out / JOURNAL_DIR, 1, proc)
    finally:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "stopped by SIGINT or SIGTERM" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == "interrupted"
    steps = pd.read_parquet(out / "steps.parquet")
    periods = steps.groupby("agent")["step"].max()
    assert periods.nunique() == 1 and periods.iloc[0] >= 5  # whole periods, both agents
    assert summary["duration_s"] == pytest.approx(0.1 * periods.iloc[0])
    for name in ("audit_a1.npz", "flight.mcap", "trajectory.png"):
        assert (out / name).is_file()
    assert not (out / "journal").exists()  # the full records replace it


def test_on_planes_from_present_positions_a_plan_gets_back_to_its_side_by_mid_horizon():
    """Decentralized planes (present positions): a neighbour appears ahead, so that the plane
    between the two present positions cuts the committed plan. The applied plan is back on its
    side of that plane (`reciprocal_halfspaces` of the positions, computed here) from the middle
    of the horizon on, not merely no farther across than the committed plan was."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    c = HalfspaceController(
        dyn,
        MPCConfig(horizon=T, time_budget_s=BUDGET_S),
        SolverConfig(),
        own_size=np.ones(3),
        reciprocal="positions",
    )
    goal = dyn.hover_state([5.0, 0.0, 1.0])
    x0 = dyn.hover_state([0.0, 0.0, 1.0])
    x0[3] = 1.0  # 1 m/s along x
    away = _forecast([[0.0, 20.0, 1.0]])
    away = NeighbourForecast(away.centers, away.A, away.b, away.samples, away.weights, away.centers)
    first = c.step(PeriodProblem(x0, goal, [away], THETA, ALPHA, DMIN))
    x1 = first.states[1]
    ahead = _forecast([[1.6, 0.0, 1.0]])
    ahead = NeighbourForecast(
        ahead.centers, ahead.A, ahead.b, ahead.samples, ahead.weights, ahead.centers
    )
    r = c.step(PeriodProblem(x1, goal, [ahead], THETA, ALPHA, DMIN))
    half = np.full(3, 0.5)
    normals, offsets, short = reciprocal_halfspaces(
        np.tile(x1[:3], (T, 1)), half, ahead.centers[None], half[None], DMIN
    )
    assert np.all(short == 0)  # 1.5 m apart: no shortfall, the plane alone
    side = np.einsum("tk,tk->t", normals[0], r.states[1:, :3]) - offsets[0]
    assert r.certified
    assert side[T // 2 - 1 :].min() >= -1e-3
    # The committed plan continued was well across it: the check has something to catch.
    committed = np.einsum("tk,tk->t", normals[0, :-1], first.states[2:, :3]) - offsets[0, :-1]
    assert committed[T // 2 - 1 :].min() < -0.1


def _braking_stand_ins(c, monkeypatch, braking=False, bounds=False, solved=True, late=False):
    """A period and `_solve`/`_model_along` stand-ins for `_braking_plan`: every QP returns a
    plan whose checks say `braking` and `bounds` (or None, unless `solved`), and the deadline
    passes during the first if `late`. The record lists each QP's levels and each
    re-linearisation's arguments."""
    plan = SimpleNamespace(
        policy=SimpleNamespace(states=np.zeros((T + 1, 12))),
        checks=SimpleNamespace(braking=braking, bounds=bounds),
    )
    period = SimpleNamespace(
        reference=SimpleNamespace(states=np.zeros((T + 1, 12))),
        deadline=time.perf_counter() + 60.0,
        inflated=SimpleNamespace(directions=lambda points: np.zeros((0, T, 3))),
        failures={"brake_qp_unsafe": 5, "brake-soft_qp_unsafe": 7},
    )
    record = SimpleNamespace(levels=[], linearised=[], plan=plan)

    def solve(*args, levels, **kwargs):
        record.levels.append(levels)
        if late:
            period.deadline = 0.0
        return plan if solved else None

    def model_along(along, failures):
        record.linearised.append((along, failures))
        return "lin", "gains"

    monkeypatch.setattr(c, "_solve", solve)
    monkeypatch.setattr(c, "_model_along", model_along)
    return period, record


@pytest.mark.parametrize("late", [False, True])
def test_a_braking_qp_is_linearised_again_only_for_a_qp_that_will_run(late, monkeypatch):
    """Every braking QP's plan fails its checks. With time left, the SQP linearises again
    before each further QP only (never after the last attempt), along the plan that failed;
    if the deadline passes during the first QP, not at all, and the budget is said to have cut
    the period."""
    c = _quadrotor()
    period, record = _braking_stand_ins(c, monkeypatch, late=late)
    stop, qps, cut = c._braking_plan(period, None, "lin", "gains", soft_rows=False)
    assert stop is None
    if late:
        assert (qps, len(record.linearised), cut) == (1, 0, True)
    else:
        assert qps == 1 + halfspace._SQP_STEPS
        assert len(record.linearised) == halfspace._SQP_STEPS and not cut
        for along, failures in record.linearised:
            assert along is record.plan.policy and failures is period.failures


@pytest.mark.parametrize("soft_rows", [False, True])
def test_a_braking_qp_s_failures_are_counted_under_its_own_kind(soft_rows, monkeypatch):
    """Each braking QP whose plan fails its checks adds one to `brake_qp_unsafe` (hard rows) or
    `brake-soft_qp_unsafe` (the last resort's soft rows), on top of the period's count."""
    c = _quadrotor()
    period, _ = _braking_stand_ins(c, monkeypatch)
    c._braking_plan(period, None, "lin", "gains", soft_rows=soft_rows)
    attempts = 1 + halfspace._SQP_STEPS
    expected = {"brake_qp_unsafe": 5, "brake-soft_qp_unsafe": 7}
    expected["brake-soft_qp_unsafe" if soft_rows else "brake_qp_unsafe"] += attempts
    assert period.failures == expected


@pytest.mark.parametrize(
    ("soft_rows", "braking", "bounds", "accepted"),
    [
        (False, True, False, True),  # hard rows: the braking checks decide
        (False, False, True, False),
        (True, False, True, True),  # soft rows: only the bounds must hold
        (True, True, False, False),
    ],
)
def test_a_braking_qp_s_plan_is_judged_by_the_checks_of_its_kind(
    soft_rows, braking, bounds, accepted, monkeypatch
):
    """The braking QP's rows are hard on the shared planes and soft on the paper's
    (`_BRAKE_LEVELS`), and its plan must pass the braking checks; the last resort's rows are
    all soft (`_LAST_BRAKE_LEVELS`), and its plan need only keep the bounds."""
    c = _quadrotor()
    period, record = _braking_stand_ins(c, monkeypatch, braking=braking, bounds=bounds)
    stop, qps, cut = c._braking_plan(period, None, "lin", "gains", soft_rows=soft_rows)
    assert (stop is record.plan) is accepted and not cut
    assert qps == (1 if accepted else 1 + halfspace._SQP_STEPS)
    levels = halfspace._LAST_BRAKE_LEVELS if soft_rows else halfspace._BRAKE_LEVELS
    assert record.levels == [levels] * qps


def test_a_braking_qp_that_finds_no_plan_ends_the_branch_without_a_budget_cut(monkeypatch):
    c = _quadrotor()
    period, record = _braking_stand_ins(c, monkeypatch, solved=False)
    assert c._braking_plan(period, None, "lin", "gains", soft_rows=False) == (None, 1, False)
    assert record.linearised == []


@pytest.mark.parametrize(("lin", "gains"), [(None, "gains"), ("lin", None), (None, None)])
def test_a_braking_qp_without_a_model_is_not_solved(lin, gains, monkeypatch):
    """Without both the linearisation and its gains (a model that failed along the way), no
    braking QP is solved and nothing says the budget cut it."""
    c = _quadrotor()
    period, record = _braking_stand_ins(c, monkeypatch)
    assert c._braking_plan(period, None, lin, gains, soft_rows=False) == (None, 0, False)
    assert record.levels == []


def test_the_check_of_an_applied_plan_names_the_first_bound_it_breaks_at_any_step():
    """`_bound_broken` on plans of the hovering quadrotor that break one thing at one step,
    step 1 (the first after x0) included: the floor, the descent envelope, and each side of a
    state bound beyond its tolerance (0.25 (1 + |bound|): 0.875 rad for the 0.5 rad tilt)."""
    c = _quadrotor()
    dyn = c.dynamics
    x0 = dyn.hover_state([0.0, 0.0, 1.0])
    hover = np.tile(x0, (T + 1, 1))
    names = dyn.state_names
    assert c._bound_broken(hover, x0) is None
    for step in (1, T):
        for change, broken in (
            ({"z": FLOOR - 0.002}, "floor"),
            ({"vz": -2.5}, "descent"),  # 0.7 m above the bound at 2.5 m/s down
            ({"theta": -0.9}, "theta"),
            ({"theta": 0.9}, "theta"),
            ({"phi": 0.9, "q": 5.0}, "phi"),
            ({"r": -4.8}, "r"),
        ):
            plan = hover.copy()
            for name, value in change.items():
                plan[step, names.index(name)] = value
            assert c._bound_broken(plan, x0) == broken, (step, change)
    within = hover.copy()
    within[1:, names.index("theta")] = -0.85
    within[1:, names.index("z")] = FLOOR - 0.0005
    assert c._bound_broken(within, x0) is None
    tilted = dyn.hover_state([0.0, 0.0, 1.0])
    tilted[names.index("theta")] = -1.0  # already beyond: a plan may not tilt it further
    plan = np.tile(tilted, (T + 1, 1))
    assert c._bound_broken(plan, tilted) is None
    plan[3, names.index("theta")] = -1.05
    assert c._bound_broken(plan, tilted) == "theta"


def test_a_rollout_that_diverges_is_counted_and_never_applied(monkeypatch):
    """Every QP plan rolls out to NaN (a model blown up): each is refused and counted as
    "rollout", and the robot flies the braking law, finite, instead."""
    c = _quadrotor()
    x0, goal = c.dynamics.hover_state([0.0, 0.0, 1.0]), c.dynamics.hover_state([3.0, 0.0, 1.0])
    rolled = []

    def blown(x, policy):
        rolled.append(1)
        return Policy(policy.inputs, np.full_like(policy.states, np.nan), policy.gains)

    monkeypatch.setattr(c, "track", blown)
    r = c.step(PeriodProblem(x0, goal, [_forecast([[4.0, 0.0, 1.0]])], THETA, ALPHA, DMIN))
    assert len(rolled) >= 2 and r.failures["rollout"] == len(rolled)
    assert r.solver_status.startswith("fallback:brake-input")
    assert np.all(np.isfinite(r.states)) and np.all(np.isfinite(r.command))
    np.testing.assert_allclose(r.command, c.dynamics.brake_input(x0, floor_z=FLOOR))


def _braking_period(c, x0, goal=None):
    """The period of a robot at x0 on its braking law, a neighbour 4 m ahead along x; the law."""
    law = c.brake_rollout(x0)
    neighbours = [_forecast([[4.0, 0.0, 1.0]])]
    problem = c._problem(x0, x0 if goal is None else goal, THETA, ALPHA, DMIN, neighbours, law)
    return c._period(problem, law, np.inf), law


def test_a_diverged_rollout_passes_no_check_of_any_branch():
    """Each check of a NaN rollout fails on its own (no slack, no bound kept), so that no
    branch's rule, whichever fields it reads, can accept it; counted once as "rollout"."""
    c = _quadrotor()
    x0, goal = c.dynamics.hover_state([0.0, 0.0, 1.0]), c.dynamics.hover_state([3.0, 0.0, 1.0])
    period, law = _braking_period(c, x0, goal)
    checks = c._checks(Policy(law.inputs, np.full_like(law.states, np.nan), law.gains), period)
    assert period.failures == {"rollout": 1}
    assert not (checks.bounds or checks.certified or checks.safe or checks.braking)
    assert not (checks.accepted or checks.obstacles_clear or checks.certificate.certified)
    slacks = [checks.certificate.min_slack, checks.far_slack, checks.reciprocal_slack]
    slacks += [checks.unpaired_slack, checks.unpaired_far_slack, checks.obstacle_slack]
    assert slacks == [-np.inf] * 6 and checks.obstacle_shortfall == np.inf
    assert checks.certificate.exact_checks == 0
    assert checks.tolerance == checks.reciprocal_tolerance == c.solver_config.feasibility_tol


def _far_pair_period():
    """A double integrator at rest with two far neighbours (60 m off): one that shares a plan
    (paired: it has reciprocal rows) and one that does not. The period and the braking law."""
    c = HalfspaceController(
        DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0),
        MPCConfig(horizon=T, time_budget_s=BUDGET_S),
        SolverConfig(),
        own_size=np.ones(3),
        reciprocal="positions",
    )
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0])
    sharing = _forecast([[60.0, 0.0, 1.0]])
    sharing = NeighbourForecast(
        sharing.centers, sharing.A, sharing.b, sharing.samples, sharing.weights, sharing.centers
    )
    silent = _forecast([[0.0, 60.0, 1.0]], seed=1)
    law = c.brake_rollout(x0)
    problem = c._problem(x0, x0, THETA, ALPHA, DMIN, [sharing, silent], law)
    assert list(problem.near_index) == [] and list(problem.far.index) == [0, 1]
    return c, c._period(problem, law, np.inf), law


def _at(law, c, where):
    """The braking law's plan moved to `where` [m] at every step after x0."""
    states = law.states.copy()
    states[1:, c.dynamics.position_index] = where
    return Policy(law.inputs, states, law.gains)


def test_a_braking_plan_keeps_the_far_bound_of_a_neighbour_without_a_plan_only():
    """The braking rule reads the far bounds of the unpaired neighbours (`unpaired_far_slack`):
    a plan into the far neighbour without a plan breaks it, and braking fails on it alone (the
    bounds and the reciprocal rows hold); a plan into the far neighbour that shares one leaves it
    intact, since that neighbour keeps to its reciprocal side (its rows catch this plan)."""
    c, period, law = _far_pair_period()
    far = period.problem.far
    into_silent = _at(law, c, [0.0, 60.0, 1.0])
    checks = c._checks(into_silent, period)
    silent_bound = far.slack(into_silent.states[1:, :3])[1].min()
    assert silent_bound < -DMIN
    assert checks.unpaired_far_slack == pytest.approx(silent_bound)
    assert checks.far_slack == pytest.approx(silent_bound) and not checks.certified
    assert checks.bounds and checks.reciprocal_slack >= 0.0
    assert not checks.braking and not checks.safe
    into_sharing = _at(law, c, [60.0, 0.0, 1.0])
    checks = c._checks(into_sharing, period)
    bounds = far.slack(into_sharing.states[1:, :3])
    assert bounds[0].min() < -DMIN < 50.0 < bounds[1].min()
    assert checks.far_slack == pytest.approx(bounds[0].min())
    assert checks.unpaired_far_slack == pytest.approx(bounds[1].min())
    assert checks.unpaired_slack == pytest.approx(bounds[1].min())
    assert checks.reciprocal_slack < -1.0 and not checks.braking
    # Where the plan stays put, every rule holds: the failures above are the plans'.
    assert c._checks(law, period).braking and c._checks(law, period).accepted


def test_the_failures_of_a_periods_checks_add_up_over_its_candidates(monkeypatch):
    """A period checks several plans against one counter: exact projections that failed or
    were skipped, and broken bounds, add up over the checks rather than keep the last."""
    c = _quadrotor()
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0])
    period, law = _braking_period(c, x0)
    real = halfspace.certify

    def partly_unsolved(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), exact_failed=2, exact_skipped=3)

    monkeypatch.setattr(halfspace, "certify", partly_unsolved)
    low = law.states.copy()
    low[1:, 2] = FLOOR - 0.01
    for _ in range(2):
        assert not c._checks(Policy(law.inputs, low, law.gains), period).bounds
    assert period.failures == {"exact_unsolved": 4, "exact_skipped": 6, "bounds:floor": 2}


def test_no_exact_check_starts_after_the_deadline():
    """A plan held beside an edge of a near neighbour, where the half-space bounds fall short
    and the exact projections certify it. With the period's deadline passed, none of those
    projections runs: each is counted as skipped and the plan's half-space bounds stand, so it
    is refused."""
    c = HalfspaceController(
        DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0),
        MPCConfig(horizon=T, time_budget_s=BUDGET_S),
        SolverConfig(),
    )
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0])
    law = c.brake_rollout(x0)
    problem = c._problem(
        x0, x0, THETA, ALPHA, DMIN, [_forecast([[1.2, 0.0, 1.0]], spread=0.1)], law
    )
    states = law.states.copy()
    states[1:, :3] = [0.28, 0.55, 1.0]  # 0.42 m off a face, beside its edge
    plan = Policy(law.inputs, states, law.gains)
    in_time = c._period(problem, law, np.inf)
    checks = c._checks(plan, in_time)
    assert checks.certified and checks.certificate.exact_checks == T and not in_time.failures
    late = c._period(problem, law, time.perf_counter())
    checks = c._checks(plan, late)
    assert late.failures == {"exact_skipped": T} and checks.certificate.exact_checks == 0
    assert not checks.certified and checks.certificate.min_slack < -1e-3


def _verdict(certified=True, safe=True, bounds=True, obstacle_slack=np.inf):
    """Checks with the given outcome: the paper's constraint (near), the reciprocal rows and
    unpaired slack (safe), the bounds and a static obstacle's margin [m]."""
    tol = SolverConfig().feasibility_tol
    certificate = halfspace.Certificate(np.full((1, T), 0.0 if certified else -1.0), 0, tol)
    slack = 0.0 if safe else -1.0
    return halfspace._Checks(
        certificate, np.inf, slack, slack, np.inf, obstacle_slack, bounds, tol, tol
    )


_KEPT = _verdict()


@pytest.mark.parametrize(
    ("has_plan", "continued", "stops", "law", "text", "qps"),
    [
        # A committed plan that passes outright is continued, with no QP.
        (True, _verdict(), [], _KEPT, "fallback:shifted", 0),
        (False, _verdict(), [], _KEPT, "fallback:brake-input", 0),
        # The braking QP with hard reciprocal rows comes first, where it finds a plan.
        (True, _verdict(certified=False), [_verdict(certified=False)], _KEPT, "fallback:brake", 1),
        # Where it finds none, a committed plan that keeps its sides is kept, before the soft QP.
        (True, _verdict(certified=False), [None], _KEPT, "fallback:committed", 1),
        # Without that, the braking QP with soft rows, while it keeps the obstacles' margins.
        (True, _verdict(safe=False), [None, _verdict(safe=False)], _KEPT, "fallback:brake-soft", 2),
        (
            False,
            _verdict(certified=False),
            [None, _verdict(safe=False)],
            _KEPT,
            "fallback:brake-soft",
            2,
        ),
        # Then the least bad of the rest: the bounds first, then the least inside an obstacle's
        # margin; between equals, the braking law.
        (True, _verdict(safe=False), [None, None], _KEPT, "fallback:brake-input", 2),
        (
            True,
            _verdict(safe=False),
            [None, None],
            _verdict(bounds=False),
            "fallback:committed-last",
            2,
        ),
        (
            True,
            _verdict(safe=False, obstacle_slack=-0.2),
            [None, _verdict(safe=False, obstacle_slack=-0.1)],
            _verdict(obstacle_slack=-0.3),
            "fallback:brake-soft",
            2,
        ),
        (
            True,
            _verdict(safe=False, obstacle_slack=-0.2),
            [None, _verdict(safe=False, obstacle_slack=-0.1)],
            _KEPT,
            "fallback:brake-input",
            2,
        ),
        # The hard braking QP's plan is applied even inside an obstacle's margin (its rows
        # were hard: it is the least far in the QP could get).
        (True, _verdict(safe=False), [_verdict(obstacle_slack=-0.1)], _KEPT, "fallback:brake", 1),
    ],
)
def test_the_fallback_chain_takes_its_branches_in_order(
    has_plan, continued, stops, law, text, qps, monkeypatch
):
    """`_fallback` on stand-ins for the checks of the committed plan, of each braking QP's plan
    (None: the QP found none) and of the braking law: the branch it applies and the QPs it
    took, for each place along the chain."""
    c = _quadrotor()
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0])
    period, brake = _braking_period(c, x0)
    reference = Policy(brake.inputs, brake.states.copy(), brake.gains)
    period = dataclasses.replace(period, reference=reference)
    monkeypatch.setattr(c, "_checks", lambda policy, _: continued if policy is reference else law)
    answers = iter(stops)

    def braking_qp(period, hold, lin, gains, soft_rows):
        checks = next(answers)
        plan = None if checks is None else SimpleNamespace(policy=brake, checks=checks)
        return plan, 1, False

    monkeypatch.setattr(c, "_braking_plan", braking_qp)
    lin, gains = c._model_along(reference, period.failures)
    done = c._fallback(period, has_plan, lin, gains)
    assert done.branch[2] == text and done.qps == qps and not done.cut
    assert next(answers, "none left") == "none left"  # no braking QP beyond those listed
    # What is committed, and so shared: the plan kept, a braking QP's stop, or (the braking
    # law) nothing new.
    kept = {"fallback:brake": brake, "fallback:brake-soft": brake, "fallback:brake-input": None}
    assert done.branch[4] is kept.get(text, halfspace._KEEP)
    # The braking law's time is measured whenever it was rolled out [s].
    assert 0.0 <= c._last_resort.seconds < 10.0


def test_the_fallback_brakes_to_a_hover_at_the_robots_heading_and_says_when_it_ran_late(
    monkeypatch,
):
    """The braking QPs hold the robot where it is, at its own heading (1 rad here, not 0); a
    braking QP cut short by the budget marks the period cut even when the committed plan is
    what is applied after it."""
    c = _quadrotor()
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0], 1.0)
    period, brake = _braking_period(c, x0)
    monkeypatch.setattr(c, "_checks", lambda policy, _: _verdict(certified=False))
    holds = []

    def late_braking_qp(period, hold, lin, gains, soft_rows):
        holds.append(hold)
        return None, 1, True

    monkeypatch.setattr(c, "_braking_plan", late_braking_qp)
    lin, gains = c._model_along(brake, period.failures)
    done = c._fallback(period, True, lin, gains)
    assert done.branch[2] == "fallback:committed" and done.cut is True and done.qps == 1
    np.testing.assert_array_equal(holds[0], c.dynamics.hover_state([0.0, 0.0, 1.0], 1.0))


@pytest.mark.parametrize("heading", [2.5, 10.0])  # 10 rad: an unwrapped heading, 3.72 mod 2π
def test_the_hold_gain_brings_a_robot_back_to_rest_at_any_heading(heading):
    """The gain that holds a committed plan's end is the LQR's along hover at that heading: a
    robot 0.36 m off its rest point comes back within 1 cm in 3 s and keeps its heading. (A
    gain for another heading turns the position feedback: linearised at heading 0 it drives
    the robot 20 m away; at the heading rounded to the radian it is still 6 cm off.)"""
    c = _quadrotor()
    dyn = c.dynamics
    rest = dyn.hover_state([0.0, 0.0, 1.0], heading)
    hold = Policy(
        np.tile(c._hover, (T, 1)),
        np.tile(rest, (T + 1, 1)),
        np.repeat(c._hold_gain(rest)[None], T, 0),
    )
    x = rest + np.where(np.isin(dyn.state_names, ["x", "y"]), [0.3, -0.2] + [0.0] * 10, 0.0)
    for _ in range(3):
        x = c.track(x, hold).states[-1]
    assert np.linalg.norm(x[:3] - rest[:3]) < 0.01
    assert abs(dyn.yaw(x) - heading) < 1e-3


def test_the_committed_plan_continued_past_its_end_holds_its_heading():
    """A plan ending at rest at heading 2.5 rad, continued a whole horizon past its end, holds
    the robot there at that heading, not at heading 0."""
    c = _quadrotor()
    dyn = c.dynamics
    end = dyn.hover_state([1.0, 2.0, 1.5], 2.5)
    c._committed = Policy(np.tile(c._hover, (T, 1)), np.tile(end, (T + 1, 1)), np.zeros((T, 4, 12)))
    c._age = T
    held = c._continued(end)
    np.testing.assert_allclose(held.states, np.tile(end, (T + 1, 1)), atol=1e-6)


def test_without_a_committed_plan_the_continued_plan_is_the_braking_law():
    c = _quadrotor()
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0]) + np.eye(12)[3] * 1.5  # 1.5 m/s along x
    continued, law = c._continued(x0), c.brake_rollout(x0)
    np.testing.assert_array_equal(continued.states, law.states)
    np.testing.assert_array_equal(continued.inputs, law.inputs)
    assert continued.states[-1, 3] < 0.75  # and the law brakes: 1.5 m/s halved in 1 s


def test_a_braking_law_from_a_state_that_blew_up_commands_hover():
    """Past a non-finite state the braking law's rollout has no input to compute: it keeps the
    hover input (finite) rather than the law's NaNs, and the checks then refuse the rollout."""
    c = _quadrotor()
    x0 = c.dynamics.hover_state([0.0, 0.0, 1.0])
    x0[3] = np.nan
    law = c.brake_rollout(x0)
    np.testing.assert_array_equal(law.inputs, np.tile(c._hover, (T, 1)))


LOW_HOVER = Path(__file__).resolve().parents[1] / "data" / "low_hover_period.npz"


def test_a_robot_at_rest_that_no_way_round_takes_plans_a_gentle_way(monkeypatch):
    """A period recorded in a 32-robot circle (tests/data/low_hover_period.npz, seed 0, with the
    LQR's terminal weight on the diagonal): a5 hovers at rest 0.45 m up, 16 m from its goal,
    and every way round towards the default target (8 m off) rolls out through the floor, the
    descent envelope or a speed bound, so it held its place on `fallback:shifted` for 55 s. The
    ways again towards a target 0.5 m off give a certified plan that keeps the floor and the
    bounds; without that pass the period falls back as it did."""
    from riskmpc.config import ScenarioConfig
    from riskmpc.runner import make_agent_controller, make_dynamics

    with np.load(LOW_HOVER, allow_pickle=False) as data:
        record = {k: data[k] for k in data.files}
    scenario = ScenarioConfig.model_validate(json.loads(str(record["scenario"])))
    dynamics = make_dynamics(scenario.model)
    agent = str(record["agent"])
    x0 = HalfspaceProblem.unpack(record["params"], dynamics.n_x, scenario.mpc.horizon).x0
    speed, height = np.linalg.norm(x0[dynamics.velocity_index]), x0[dynamics.position_index][2]
    assert speed < 1e-3 and height < 0.5

    reaches, target = [], HalfspaceController._target

    def recorded(self, x0, goal, reach=None):
        reaches.append((reach, self._free_flight))
        return target(self, x0, goal, reach)

    monkeypatch.setattr(HalfspaceController, "_target", recorded)

    def plan():
        controller = make_agent_controller(scenario, dynamics, agent)
        return controller.replan(record["params"], record["initial_guess"])

    solves = count_daqp_solves(monkeypatch)
    gentle = plan()
    assert gentle.certified and gentle.solver_status.startswith("certified:gentle-")
    assert gentle.qps == len(solves)  # the first pass's QPs and the gentle pass's
    # First the default target (None), then 0.25 free flights (0.5 m at 2 m/s and T = 20).
    assert reaches[0][0] is None and reaches[-1][0] == pytest.approx(0.25 * reaches[-1][1])
    assert reaches[-1][0] == pytest.approx(0.5)
    states = gentle.states
    floor = scenario.world.floor_z + scenario.world.floor_clearance
    assert states[1:, dynamics.position_index.start + 2].min() >= floor - 1e-3
    names = list(dynamics.state_names)
    tilt = states[:, [names.index("phi"), names.index("theta")]]
    assert np.abs(tilt).max() < 1.5 * dynamics.x_ub[names.index("phi")]  # no flip
    speeds = np.linalg.norm(states[:, dynamics.velocity_index], axis=1)
    assert speeds.max() < scenario.model.max_speed
    # The gentle target: the plan ends near where it started (the target 0.5 m off, the way
    # round pushed aside), not on its way to a target 8 m off.
    moved = np.linalg.norm(states[-1, dynamics.position_index] - x0[dynamics.position_index])
    assert moved < 1.0
    monkeypatch.setattr(halfspace, "_GENTLE_MPS", 0.0)
    assert plan().solver_status == "fallback:shifted"
