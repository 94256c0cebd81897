"""The numerical simulator's collision detector on hand-built trajectories with known answers.

Each geometry test builds the 1 ms trajectories itself and hands them to the detector, so the
expected distances and times come from the construction (closed-form, with explicit cos/sin),
not from the code under test. The timing tests go through `step` with a double integrator,
whose RK4 plant is exact under a held acceleration.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from riskmpc.config import AgentConfig, SimConfig
from riskmpc.dynamics import DoubleIntegrator, Quadrotor
from riskmpc.sim import NumericalSimulator
from riskmpc.sim.monitor import CommandError
from riskmpc.types import ExitStatus

YAW = math.radians(30.0)
# The other agent's box: long in its body x so that a wrong rotation moves its faces a lot.
LONG = (4.0, 1.0, 2.0)
# Our own shape: tiny, so dist(z_other, O_me) never decides the pair's minimum.
TINY = (0.02, 0.02, 0.02)
QUAD = Quadrotor()


def _simulator(me=TINY, other=LONG, collision="point", dynamics=QUAD, other_yaw=YAW):
    agents = [
        AgentConfig(id="me", start=(-20.0, 0.0, 0.0), goal=(20.0, 0.0, 0.0), shape_size=me),
        AgentConfig(
            id="other",
            start=(0.0, 0.0, 0.0),
            goal=(0.0, 0.0, 0.0),
            shape_size=other,
            start_yaw=other_yaw,
        ),
    ]
    sim = NumericalSimulator(dynamics, agents, SimConfig(collision=collision), 0.1)
    sim.reset()
    return sim


def _states(positions, yaw=0.0):
    """Quadrotor states (n, 12) at `positions` (n, 3) with heading `yaw` [rad]."""
    positions = np.atleast_2d(np.asarray(positions, float))
    return np.array([QUAD.hover_state(p, yaw) for p in positions])


def _body_to_world(local, yaw=YAW):
    """World point of body-frame coordinates `local` (n, 3) of a box at the origin yawed by yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.atleast_2d(np.asarray(local, float))
    return np.column_stack(
        [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]]
    )


def _check(sim, me_positions, other_positions=None, me_yaw=0.0, other_yaw=YAW, t0=0.0):
    me = _states(me_positions, me_yaw)
    if other_positions is None:
        other_positions = np.zeros((len(me), 3))
    other = _states(other_positions, other_yaw)
    times = t0 + 1e-3 * np.arange(len(me))
    hit = sim._monitor._check({"me": me, "other": other}, times)
    return hit, sim.pairs[("me", "other")]


def test_a_point_entering_an_axis_aligned_box_collides_at_the_first_sample_inside():
    sim = _simulator(other_yaw=0.0)
    # Along the world x axis towards the face x = -2 (half length), one 0.25 m step per sample:
    # samples at -3.0, -2.75, -2.5, -2.25, -2.0 (on the face), -1.75 (inside).
    xs = -3.0 + 0.25 * np.arange(6)
    hit, pair = _check(sim, np.column_stack([xs, np.zeros(6), np.zeros(6)]), other_yaw=0.0)
    assert hit
    assert pair.point_to_shape == 0.0
    assert pair.collision_time == pytest.approx(4e-3, abs=1e-12)  # the sample on the face
    assert pair.center_distance == pytest.approx(1.75, abs=1e-12)


def test_a_point_entering_a_box_yawed_by_30_degrees_collides_only_inside_the_turned_box():
    sim = _simulator()
    # Along the box's body x axis from 3 m out to 1.5 m from the centre (inside from 2 m on).
    # Unrotated, the box would not contain these points: their world |y| exceeds 0.5 m.
    body_x = np.array([3.0, 2.5, 2.1, 1.9, 1.5])
    path = _body_to_world(np.column_stack([body_x, np.zeros(5), np.zeros(5)]))
    assert np.all(np.abs(path[2:, 1]) > 0.5)
    hit, pair = _check(sim, path)
    assert hit
    assert pair.collision_time == pytest.approx(3e-3, abs=1e-12)  # body x = 1.9


def test_the_box_turns_with_the_other_agents_yaw_not_ours():
    sim = _simulator()
    # Inside the +30 degree box, outside the -30 degree one and outside the unrotated one.
    inside = _body_to_world([[1.8, 0.0, 0.0]])
    hit, pair = _check(sim, inside, me_yaw=-YAW)
    assert hit and pair.point_to_shape == 0.0
    sim = _simulator()
    # Inside the -30 degree box only: must not collide with the +30 degree one; its distance
    # to the +30 degree box is read off in that box's body frame.
    mirrored = _body_to_world([[1.8, 0.0, 0.0]], yaw=-YAW)
    local = _body_to_world(mirrored, yaw=-YAW)[0]  # rotate back by -30 degrees
    excess = np.maximum(np.abs(local) - np.array(LONG) / 2, 0.0)
    hit, pair = _check(sim, mirrored, me_yaw=YAW)
    assert not hit and pair.collision_time is None
    assert pair.point_to_shape == pytest.approx(np.linalg.norm(excess), abs=1e-12)
    assert pair.point_to_shape > 0.5


def test_a_point_grazing_a_face_collides_at_the_touching_sample():
    sim = _simulator(other_yaw=0.0)
    # Parallel to the face y = +0.5 (half width), dropping onto it at the fourth sample only.
    ys = np.array([0.75, 0.625, 0.5625, 0.5, 0.5625, 0.75])
    path = np.column_stack([np.linspace(-1.0, 1.0, 6), ys, np.zeros(6)])
    hit, pair = _check(sim, path, other_yaw=0.0)
    assert hit
    assert pair.point_to_shape == 0.0
    assert pair.collision_time == pytest.approx(3e-3, abs=1e-12)


def test_a_point_passing_a_yawed_box_reports_the_analytic_minimum_distance_and_no_collision():
    sim = _simulator()
    # Along the box's body x axis at body y = 0.5 + 0.3 (0.3 m off its long face), then past
    # the corner: closest approach 0.3 m, reached while |body x| <= 2.
    body_x = np.linspace(-3.0, 3.0, 61)
    path = _body_to_world(np.column_stack([body_x, np.full(61, 0.8), np.zeros(61)]))
    hit, pair = _check(sim, path)
    assert not hit and pair.collision_time is None
    assert pair.point_to_shape == pytest.approx(0.3, abs=1e-12)
    assert pair.center_distance == pytest.approx(0.8, abs=1e-12)
    # Against the unrotated box the same path comes much closer: a detector that ignored the
    # yaw could not report 0.3 m above.
    flat = _simulator(other_yaw=0.0)
    _, flat_pair = _check(flat, path, other_yaw=0.0)
    assert abs(flat_pair.point_to_shape - 0.3) > 0.1


def test_pair_metrics_keep_the_minimum_and_the_first_collision_time_across_checks():
    sim = _simulator(other_yaw=0.0)
    far = np.array([[-3.0, 0.0, 0.0], [-2.6, 0.0, 0.0]])  # 0.6 m from the face x = -2
    assert not _check(sim, far, other_yaw=0.0)[0]
    assert sim.pairs[("me", "other")].point_to_shape == pytest.approx(0.6, abs=1e-12)
    inside = np.array([[-1.0, 0.0, 0.0], [-1.5, 0.0, 0.0]])
    assert _check(sim, inside, other_yaw=0.0, t0=0.5)[0]
    farther = np.array([[-5.0, 0.0, 0.0], [-5.0, 0.0, 0.0]])
    hit, pair = _check(sim, farther, other_yaw=0.0, t0=0.7)
    assert not hit  # each check reports its own samples
    assert pair.point_to_shape == 0.0 and pair.collision_time == pytest.approx(0.5)
    assert pair.center_distance == pytest.approx(1.0)
    assert _check(sim, inside, other_yaw=0.0, t0=0.9)[0]
    assert pair.collision_time == pytest.approx(0.5)  # the first collision is kept


def test_the_reverse_direction_counts_too():
    # The other agent's centre entering OUR box (ours is the long one, unrotated).
    sim = _simulator(me=(4.0, 1.0, 2.0), other=TINY, other_yaw=0.0)
    other = np.array([[0.0, 1.0, 0.0], [0.0, 0.4, 0.0]])
    hit, pair = _check(sim, np.zeros((2, 3)), other_positions=other, other_yaw=0.0)
    assert hit and pair.collision_time == pytest.approx(1e-3)


# Shapes mode: two 2 m cubes 1.5 m apart overlap although neither centre is in the other.
CUBE = (2.0, 2.0, 2.0)


def test_shapes_mode_detects_overlapping_boxes_whose_centres_are_outside():
    # Away from the origin, so that both boxes must be placed at their agents' positions.
    offset = np.array([5.0, -2.0, 1.0])
    overlap = np.array([[-1.5, 0.0, 0.0]] * 3) + offset
    other = np.array([offset] * 3)
    points = _simulator(me=CUBE, other=CUBE, other_yaw=0.0)
    hit, pair = _check(points, overlap, other, other_yaw=0.0)
    assert not hit and pair.point_to_shape == pytest.approx(0.5, abs=1e-12)
    assert pair.center_distance == pytest.approx(1.5, abs=1e-12)
    shapes = _simulator(me=CUBE, other=CUBE, collision="shapes", other_yaw=0.0)
    hit, pair = _check(shapes, overlap, other, other_yaw=0.0)
    assert hit
    # Boxes are compared at the end of the period only: the last sample's time.
    assert pair.collision_time == pytest.approx(2e-3, abs=1e-12)


def test_shapes_mode_checks_the_end_of_the_period_and_counts_touching_boxes():
    shapes = _simulator(me=CUBE, other=CUBE, collision="shapes", other_yaw=0.0)
    path = np.array([[-1.5, 0.0, 0.0], [-2.5, 0.0, 0.0]])  # overlap, then 0.5 m apart
    hit, pair = _check(shapes, path, other_yaw=0.0)
    assert not hit and pair.collision_time is None
    # Apart, then face to face at x = -1 at the end: touching boxes collide.
    path = np.array([[-2.5, 0.0, 0.0], [-2.0, 0.0, 0.0]])
    hit, pair = _check(shapes, path, other_yaw=0.0, t0=0.2)
    assert hit and pair.collision_time == pytest.approx(0.201, abs=1e-12)
    assert pair.point_to_shape == pytest.approx(0.5, abs=1e-12)  # no centre inside a box


def test_shapes_mode_turns_the_boxes_with_their_yaw():
    # A 4 x 1 box yawed by 30 degrees and a 0.2 m cube centred 0.2 m beyond the end of the
    # box's long axis: the cube reaches (0.1 (cos 30 + sin 30) = 0.137 m) back towards it,
    # short of the end face but past it if the box were turned the other way or not at all.
    # Separation along the long axis: 0.2 - 0.137 = 0.063 m.
    small = (0.2, 0.2, 0.2)
    centre = _body_to_world([[2.2, 0.0, 0.0]])[0]
    apart = _simulator(me=small, collision="shapes")
    hit, pair = _check(apart, np.array([centre, centre]))
    assert not hit and pair.collision_time is None
    # Just inside the long face's end: the cube now overlaps the turned box.
    centre = _body_to_world([[2.1, 0.0, 0.0]])[0]
    touching = _simulator(me=small, collision="shapes")
    hit, pair = _check(touching, np.array([centre, centre]))
    assert hit and pair.point_to_shape > 0.0  # the cube's centre stays outside the box
    # The cube's box turns with its own yaw too: yawed by 30 degrees, its side faces the end
    # face squarely and it reaches back 0.1 m only, short of the face from 2.12 m; unturned
    # it reaches back 0.137 m, past the face.
    centre = _body_to_world([[2.12, 0.0, 0.0]])[0]
    square = _simulator(me=small, collision="shapes")
    hit, _ = _check(square, np.array([centre, centre]), me_yaw=YAW)
    assert not hit
    turned = _simulator(me=small, collision="shapes")
    hit, _ = _check(turned, np.array([centre, centre]))
    assert hit


# Timing through `step`: a double integrator pushed at 2 m/s^2 from rest at x = -3 towards a
# 2 m cube at the origin reaches its face x = -1 when 2 = t^2, t = sqrt(2) = 1.41421 s. The
# first 1 ms plant sample inside is t = 1.415 s, in the 15th control period.
DI = DoubleIntegrator(dim=3, max_accel=2.0, max_speed=3.0)


def _di_simulator(collision="point", me=TINY):
    agents = [
        AgentConfig(id="me", start=(-3.0, 0.0, 0.0), goal=(9.0, 0.0, 0.0), shape_size=me),
        AgentConfig(id="other", start=(0.0, 0.0, 0.0), goal=(0.0, 0.0, 0.0), shape_size=CUBE),
    ]
    return NumericalSimulator(DI, agents, SimConfig(collision=collision, t_final=5.0), 0.1)


def test_collision_time_is_the_first_plant_step_inside_and_the_status_follows():
    sim = _di_simulator()
    sim.reset()
    push = {"me": np.array([2.0, 0.0, 0.0]), "other": np.zeros(3)}
    statuses = []
    for _ in range(20):
        _, status, info = sim.step(push)
        statuses.append(status)
        if status.is_terminal:
            break
    assert statuses == [ExitStatus.RUNNING] * 14 + [ExitStatus.COLLISION]
    assert info.time == pytest.approx(1.5)
    pair = sim.pairs[("me", "other")]
    assert pair.collision_time == pytest.approx(1.415, abs=1e-9)
    # The detector's own distances agree with the closed form along the 1 ms trajectory.
    x = info.trajectories["me"][:, 0]
    t = np.linspace(1.4, 1.5, 101)
    np.testing.assert_allclose(x, -3.0 + t**2, atol=1e-12)


def test_shapes_mode_reports_the_end_of_the_period_it_detects_the_overlap_in():
    # Our 1 m cube meets the other's face x = -1 when x = -1.5, t^2 = 1.5, t = 1.2247 s, in the
    # 13th period; its centre would enter only at 1.415 s. Boxes are compared at each period's
    # end, so the collision is reported at t = 1.3 s, two periods before the point mode's.
    sim = _di_simulator(collision="shapes", me=(1.0, 1.0, 1.0))
    sim.reset()
    push = {"me": np.array([2.0, 0.0, 0.0]), "other": np.zeros(3)}
    statuses = []
    for _ in range(20):
        _, status, _ = sim.step(push)
        statuses.append(status)
        if status.is_terminal:
            break
    assert statuses == [ExitStatus.RUNNING] * 12 + [ExitStatus.COLLISION]
    assert sim.pairs[("me", "other")].collision_time == pytest.approx(1.3, abs=1e-9)


def test_reset_places_every_agent_at_rest_at_its_start_and_heading_and_checks_it():
    # The other's yawed box covers our start only because it is turned by 30 degrees.
    inside = _body_to_world([[1.8, 0.0, 0.0]])[0] + np.array([4.0, 1.0, 0.0])
    agents = [
        AgentConfig(id="me", start=tuple(inside), goal=(20.0, 0.0, 0.0), shape_size=TINY),
        AgentConfig(
            id="other", start=(4.0, 1.0, 0.0), goal=(4.0, 1.0, 0.0), shape_size=LONG, start_yaw=YAW
        ),
    ]
    sim = NumericalSimulator(QUAD, agents, SimConfig(), 0.1)
    states = sim.reset()
    assert QUAD.yaw(states["other"]) == YAW and QUAD.yaw(states["me"]) == 0.0
    np.testing.assert_array_equal(states["me"][:3], inside)
    np.testing.assert_array_equal(states["other"][3:], np.r_[0.0, 0.0, 0.0, 0.0, 0.0, YAW, 0, 0, 0])
    assert sim.pairs[("me", "other")].collision_time == 0.0
    assert sim.time == 0.0 and sim.path_length == {"me": 0.0, "other": 0.0}


def test_path_length_adds_up_the_1ms_steps_and_commands_are_clipped_to_the_bounds():
    sim = _di_simulator()
    sim.reset()
    # 2.02 m/s^2 asked (within 1 % of the range past the bound), 2 m/s^2 allowed:
    # x = -3 + t^2 as under a 2 m/s^2 push; the other one is pulled down at -2.02 m/s^2,
    # clipped to -2 m/s^2: z = -t^2. Further out, a command is refused naming the agent.
    push = {"me": np.array([2.02, 0.0, 0.0]), "other": np.array([0.0, 0.0, -2.02])}
    with pytest.raises(CommandError, match="agent 'me'"):
        _di_simulator().step({"me": np.array([10.0, 0, 0]), "other": np.zeros(3)})
    for _ in range(10):
        states, status, _ = sim.step(push)
    assert status is ExitStatus.RUNNING
    np.testing.assert_allclose(states["me"][:4], [-2.0, 0.0, 0.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(states["other"], [0.0, 0.0, -1.0, 0.0, 0.0, -2.0], atol=1e-12)
    assert sim.path_length == pytest.approx({"me": 1.0, "other": 1.0}, abs=1e-12)


def test_the_plant_integrates_at_the_configured_plant_step():
    agents = [
        AgentConfig(id="me", start=(-3.0, 0.0, 0.0), goal=(9.0, 0.0, 0.0), shape_size=TINY),
        AgentConfig(id="other", start=(0.0, 0.0, 0.0), goal=(0.0, 0.0, 0.0), shape_size=CUBE),
    ]
    sim = NumericalSimulator(DI, agents, SimConfig(plant_dt=2e-3), 0.1)
    sim.reset()
    _, _, info = sim.step({"me": np.zeros(3), "other": np.zeros(3)})
    assert info.trajectories["me"].shape == (51, 6)


def _goal_simulator(offset: float, t_final: float = 5.0):
    # "me" starts `offset` metres from its goal; "other" starts at its goal.
    agents = [
        AgentConfig(id="me", start=(2.0, 3.0, 0.0), goal=(2.0 + offset, 3.0, 0.0), shape_size=TINY),
        AgentConfig(id="other", start=(9.0, 0.0, 0.0), goal=(9.0, 0.0, 0.0), shape_size=TINY),
    ]
    sim = NumericalSimulator(DI, agents, SimConfig(goal_tolerance=0.25, t_final=t_final), 0.1)
    sim.reset()
    return sim


HOLD = {"me": np.zeros(3), "other": np.zeros(3)}


def test_goal_reached_within_the_tolerance_inclusive_and_kept_while_there():
    sim = _goal_simulator(0.25)  # exactly on the tolerance
    _, status, _ = sim.step(HOLD)
    assert status is ExitStatus.GOAL_REACHED
    assert sim.goal_times == {"me": pytest.approx(0.1), "other": pytest.approx(0.1)}
    _, status, _ = sim.step(HOLD)
    assert status is ExitStatus.GOAL_REACHED
    assert sim.goal_times["me"] == pytest.approx(0.1)  # the first arrival is kept
    # Pushed 0.01 m away from the goal: no longer there.
    away = {"me": np.array([-2.0, 0.0, 0.0]), "other": np.zeros(3)}
    assert sim.step(away)[1] is ExitStatus.RUNNING
    assert sim.goal_times == {"me": None, "other": pytest.approx(0.1)}


def test_an_agent_beyond_the_tolerance_has_not_arrived():
    sim = _goal_simulator(0.2500001)
    _, status, _ = sim.step(HOLD)
    assert status is ExitStatus.RUNNING and sim.goal_times == {"me": None, "other": 0.1}


def test_the_time_limit_ends_the_run_at_t_final():
    sim = _goal_simulator(3.0, t_final=0.3)
    statuses = [sim.step(HOLD)[1] for _ in range(3)]
    assert statuses == [ExitStatus.RUNNING, ExitStatus.RUNNING, ExitStatus.TIME_LIMIT]


def test_a_swarm_s_pair_metrics_equal_an_exact_distance_per_pair():
    """Six robots with their own sizes and yaws, moving: every pair's closest approach is the
    smaller of both directed point-to-box distances, each an exact QP projection (Clarabel)."""
    from riskmpc.geometry import box, point_distance
    from riskmpc.sim.monitor import RunMonitor

    rng = np.random.default_rng(11)
    ids = [f"r{k}" for k in range(6)]
    sizes = {a: tuple(rng.uniform(0.3, 2.0, 3)) for a in ids}
    agents = [
        AgentConfig(
            id=a, start=tuple(rng.normal(scale=4.0, size=3)), goal=(0, 0, 0), shape_size=sizes[a]
        )
        for a in ids
    ]
    monitor = RunMonitor(QUAD, agents, SimConfig())
    starts = {a.id: QUAD.hover_state(a.start) for a in agents}
    monitor.reset(starts)
    samples = {}
    for a in ids:
        path = np.array(starts[a][:3]) + np.cumsum(rng.normal(scale=0.3, size=(8, 3)), axis=0)
        yaws = rng.uniform(-np.pi, np.pi, 8)
        samples[a] = np.array([QUAD.hover_state(p, y) for p, y in zip(path, yaws, strict=True)])
    monitor.update(samples, 1e-3 * np.arange(8))
    for (a, b), metrics in monitor.pairs.items():
        exact = np.inf
        for k in range(8):
            pa, pb = samples[a][k], samples[b][k]
            exact = min(
                exact,
                point_distance(pa[:3], box(sizes[b], pb[:3], yaw=pb[8])),
                point_distance(pb[:3], box(sizes[a], pa[:3], yaw=pa[8])),
            )
        exact = min(exact, point_distance(starts[a][:3], box(sizes[b], starts[b][:3])))
        exact = min(exact, point_distance(starts[b][:3], box(sizes[a], starts[a][:3])))
        assert metrics.point_to_shape == pytest.approx(exact, abs=1e-7)
