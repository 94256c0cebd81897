"""Commands every plant accepts (finite, of the model's size, within its bounds up to 1 %), and what
the run monitor measures: closest approaches, obstacles, goals, tilt, the lowest altitude."""

from __future__ import annotations

import numpy as np
import pytest

from riskmpc.config import AgentConfig, ObstacleConfig, SimConfig
from riskmpc.dynamics import FIREFLY, Quadrotor
from riskmpc.geometry import box_point_distance
from riskmpc.sim.monitor import CommandError, RunMonitor, checked_commands
from riskmpc.types import ExitStatus

DYN = Quadrotor(FIREFLY)


def test_a_command_just_beyond_a_bound_is_clipped_to_it():
    top = DYN.u_ub[0]
    got = checked_commands(DYN, ["a1"], {"a1": np.array([top * 1.005, 0.0, 0.0, -0.301])})
    np.testing.assert_array_equal(got["a1"], [top, 0.0, 0.0, -0.3])


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (np.array([np.nan, 0.0, 0.0, 0.0]), "not finite"),
        (np.array([10.0, 0.0, 0.0]), "4 elements"),
        (np.array([10.0, 0.0, 0.0, 0.31]), r"out of range in \['moment_z'\]"),
    ],
)
def test_a_bad_command_is_refused_naming_the_agent(command, message):
    with pytest.raises(CommandError, match=f"agent 'a2': .*{message}"):
        checked_commands(DYN, ["a1", "a2"], {"a1": DYN.hover_input(), "a2": command})
    with pytest.raises(CommandError, match="agent 'a2': no command"):
        checked_commands(DYN, ["a1", "a2"], {"a1": DYN.hover_input()})


def _monitor(sim=None, obstacles=(), goals=((5.0, 0.0, 1.0), (5.0, 9.0, 2.0))):
    agents = [
        AgentConfig(id="a1", start=(0.0, 0.0, 1.0), goal=goals[0], shape_size=(1.0, 1.0, 1.0)),
        AgentConfig(id="a2", start=(0.0, 9.0, 2.0), goal=goals[1], shape_size=(1.0, 1.0, 1.0)),
    ]
    monitor = RunMonitor(DYN, agents, sim or SimConfig(), obstacles)
    states = {a.id: DYN.hover_state(np.array(a.start), 0.0) for a in agents}
    monitor.reset(states)
    return monitor, states


def _held(state, n=11):
    return np.repeat(np.asarray(state)[None], n, axis=0)


def test_the_lowest_altitude_counts_every_plant_sample_not_only_control_instants():
    monitor, states = _monitor()
    dip = _held(states["a1"], 101)
    dip[50, 2] = 0.37  # between two control instants: both ends stay at 1 m
    monitor.update({"a1": dip, "a2": _held(states["a2"], 101)}, np.linspace(0.0, 0.1, 101))
    assert monitor.report()["min_altitude_plant_m"] == 0.37


def test_the_largest_roll_and_pitch_of_each_robot_are_reported():
    monitor, states = _monitor()
    names = DYN.state_names
    rolled, pitched = _held(states["a1"]), _held(states["a2"])
    rolled[4, names.index("phi")] = -0.4
    pitched[7, names.index("theta")] = 0.6
    pitched[8, names.index("phi")] = 0.2
    monitor.update({"a1": rolled, "a2": pitched}, np.linspace(0.0, 0.1, 11))
    assert monitor.report()["max_tilt_rad"] == {"a1": 0.4, "a2": 0.6}


def test_a_goal_counts_where_the_period_ends_and_is_lost_when_left():
    monitor, states = _monitor(goals=((5.0, 0.0, 1.0), (0.0, 9.0, 2.0)))  # a2 starts at its goal
    times = np.linspace(0.0, 0.1, 11)
    through = _held(states["a1"])
    through[:, 0] = np.linspace(4.9, 5.9, 11)  # passes its goal, ends 0.9 m beyond it
    assert monitor.update({"a1": through, "a2": _held(states["a2"])}, times) is ExitStatus.RUNNING
    assert monitor.goal_times == {"a1": None, "a2": 0.1}
    arrives = _held(states["a1"])
    arrives[:, 0] = np.linspace(7.0, 5.1, 11)  # within 0.25 m of it at the last sample only
    status = monitor.update({"a1": arrives, "a2": _held(states["a2"])}, times + 0.1)
    assert status is ExitStatus.GOAL_REACHED and monitor.goal_times["a1"] == 0.2
    leaves = _held(states["a2"])
    leaves[:, 1] = np.linspace(9.0, 9.5, 11)
    monitor.update({"a1": _held(arrives[-1]), "a2": leaves}, times + 0.2)
    assert monitor.goal_times == {"a1": 0.2, "a2": None}


def test_the_time_limit_is_reached_at_t_final_exactly():
    monitor, states = _monitor(SimConfig(t_final=0.2))
    held = {a: _held(x) for a, x in states.items()}
    assert monitor.update(held, np.linspace(0.0, 0.1, 11)) is ExitStatus.RUNNING
    assert monitor.update(held, np.linspace(0.1, 0.2, 11)) is ExitStatus.TIME_LIMIT


def test_each_closest_approach_is_kept_when_only_the_other_one_shrinks():
    """Centre distance and point-to-shape distance reach their minima in different periods (a
    turned box): each pair keeps both minima, checked against an independent distance."""

    monitor, states = _monitor()
    psi = DYN.state_names.index("psi")
    times = np.linspace(0.0, 0.1, 11)

    def period(offset, yaw, start):
        b = _held(states["a1"])
        b[:, :3] = states["a1"][:3] + np.asarray(offset)
        b[:, psi] = yaw
        monitor.update({"a1": _held(states["a1"]), "a2": b}, times + start)

    def point_to_shape(offset, yaw):
        c, s = np.cos(yaw), np.sin(yaw)
        turned = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        to_a2 = box_point_distance(np.zeros(3), np.ones(3), np.asarray(offset), turned)
        return min(float(to_a2), float(box_point_distance(offset, np.ones(3), np.zeros(3))))

    period((2.0, 0.0, 0.0), np.pi / 4, 0.0)  # centre 2 m; a1's centre to a2's corner
    period((1.9, 0.0, 0.0), 0.0, 0.1)  # centre 1.9 m, but both faces flat: 1.4 m
    pair = monitor.pairs[("a1", "a2")]
    assert pair.center_distance == pytest.approx(1.9)
    assert pair.point_to_shape == pytest.approx(point_to_shape((2.0, 0.0, 0.0), np.pi / 4))
    assert pair.point_to_shape < point_to_shape((1.9, 0.0, 0.0), 0.0)


def test_touching_boxes_are_a_collision_where_the_period_ends():
    """Shapes model: two 1 m cubes overlap only at the period's last sample, neither centre
    inside the other's box."""

    monitor, states = _monitor(SimConfig(collision="shapes"))
    closing = _held(states["a1"])
    closing[:, :3] = states["a1"][:3] + np.linspace([3.0, 0.0, 0.0], [0.95, 0.0, 0.0], 11)
    status = monitor.update({"a1": _held(states["a1"]), "a2": closing}, np.linspace(0, 0.1, 11))
    assert status is ExitStatus.COLLISION
    assert monitor.pairs[("a1", "a2")].point_to_shape > 0.4
    assert monitor.pairs[("a1", "a2")].collision_time == 0.1


def test_the_distance_to_a_turned_oblong_obstacle_is_measured_in_its_frame():
    yaw, centre, size = 0.3, np.array([3.0, 1.0, 1.5]), np.array([2.0, 0.6, 1.0])
    obstacle = ObstacleConfig(center=tuple(centre), size=tuple(size), yaw=yaw)
    monitor, states = _monitor(obstacles=[obstacle])
    points = np.array([[3.0, 2.5, 2.6], [4.6, 1.0, 0.4], [1.0, 0.0, 1.5], [3.0, 1.2, 1.5]])
    path = _held(states["a1"], len(points))
    path[:, :3] = points
    monitor.update({"a1": path, "a2": _held(states["a2"], len(points))}, np.arange(4) * 0.03)
    c, s = np.cos(yaw), np.sin(yaw)
    local = (points - centre) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    outside = np.linalg.norm(np.maximum(np.abs(local) - size / 2, 0.0), axis=1)
    assert outside[-1] == 0.0  # the last point is inside
    report = monitor.report()["obstacles"]
    assert report["a1-obstacle0"]["min_point_to_shape_m"] == 0.0
    assert report["a1-obstacle0"]["collision_time_s"] == pytest.approx(0.09)
    assert report["a2-obstacle0"]["collision_time_s"] is None
    fresh, _ = _monitor(obstacles=[obstacle])
    path[-1, :3] = points[0]
    fresh.update({"a1": path, "a2": _held(states["a2"], len(points))}, np.arange(4) * 0.03)
    got = fresh.report()["obstacles"]["a1-obstacle0"]["min_point_to_shape_m"]
    assert got == pytest.approx(outside[:-1].min(), abs=1e-12)


def test_a_refused_command_names_its_agent_as_an_attribute():
    with pytest.raises(CommandError) as refused:
        checked_commands(DYN, ["a1"], {"a1": np.full(4, np.inf)})
    assert refused.value.agent_id == "a1"


def test_every_pair_keeps_its_own_closest_approach():
    starts = {"a1": (0.0, 0.0, 1.0), "a2": (3.0, 0.0, 1.0), "a3": (0.0, 7.0, 1.0)}
    agents = [
        AgentConfig(id=a, start=p, goal=(p[0], p[1] + 20.0, 1.0), shape_size=(1.0, 1.0, 1.0))
        for a, p in starts.items()
    ]
    monitor = RunMonitor(DYN, agents, SimConfig())
    states = {a: DYN.hover_state(np.array(p), 0.0) for a, p in starts.items()}
    monitor.reset(states)
    monitor.update({a: _held(x) for a, x in states.items()}, np.linspace(0.0, 0.1, 11))
    got = {pair: m.center_distance for pair, m in monitor.pairs.items()}
    assert got == pytest.approx(
        {("a1", "a2"): 3.0, ("a1", "a3"): 7.0, ("a2", "a3"): np.hypot(3, 7)}
    )
    assert monitor.pairs[("a1", "a3")].point_to_shape == pytest.approx(6.5)
