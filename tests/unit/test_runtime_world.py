"""The world and the agent nodes of `--runtime zenoh`, on an in-process bus instead of a network.

`Bus` stands in for the Zenoh sessions of every process of a run: a put reaches every matching
subscriber at once, on the putting thread, as Zenoh's callback threads would hand it over. The
processes' own entry points run on it, `world_main` on the test's thread and each agent's
`node_main` on a thread of its own, with `open_session` patched to hand them the bus. So the
barrier protocol, the world's paced clock and its braking law are checked against the lockstep
loop and against the model, in seconds and without processes;
tests/integration/test_runtime_zenoh.py runs the same over real Zenoh.
"""

from __future__ import annotations

import os
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import COMPARABLE_CROSSING, require  # noqa: E402

require("msgspec")

from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.runtime import node as node_module  # noqa: E402
from riskmpc.runtime import world as world_module  # noqa: E402
from riskmpc.runtime.faults import Faults  # noqa: E402
from riskmpc.runtime.lockstep import run_scenario  # noqa: E402
from riskmpc.runtime.node import NodeReport, NodeSpec  # noqa: E402
from riskmpc.runtime.transport import Keys  # noqa: E402
from riskmpc.runtime.world import WorldReport, WorldSpec, _ticks_per_period, _World  # noqa: E402
from riskmpc.types import ExitStatus  # noqa: E402
from riskmpc.wire.messages import Command, encode, now_ns  # noqa: E402
from stand_in_bus import RUN, Bus, Pipe, patch_sessions  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = {
    **COMPARABLE_CROSSING,
    "sim.real_time_factor": 0.0,
    # A world that hears no command (a bug) gives up on a period after this long [s].
    "runtime.barrier_timeout_s": 5.0,
}
WATCHDOG_S = 20.0  # a run that is not over by then is interrupted after its period


def _world(scenario, bus, alive, interrupt=None, faults=None) -> _World:
    spec = WorldSpec(scenario.model_dump(mode="json"), RUN, "tcp/127.0.0.1:1", faults or Faults())
    interrupt = threading.Event() if interrupt is None else interrupt
    return world_module._World(spec, bus, SimpleNamespace(value=0.0), alive, interrupt)


@contextmanager
def _watchdog():
    """An interrupt that a timer sets after WATCHDOG_S: a hung run ends instead of the test."""
    interrupt = threading.Event()
    timer = threading.Timer(WATCHDOG_S, interrupt.set)
    timer.start()
    try:
        yield interrupt
    finally:
        timer.cancel()


def _moving(world: _World, agent: str, vx: float) -> None:
    """Give a robot of the world's plant a velocity vx [m/s] (the plant owns the states)."""
    state = world.plant.states[agent].copy()
    state[3] = vx
    world.plant.states[agent] = state
    world.states[agent] = state.copy()


def _report(world: _World) -> WorldReport:
    return WorldReport.before_run(0, world.ids, world.clocks)


def _nodes(scenario, live, stop):
    """Start `node_main` of each live agent on a thread; returns their pipes and threads."""
    spec = scenario.model_dump(mode="json")
    pipes = {a: Pipe() for a in live}
    errors: list[BaseException] = []

    def main(agent: str) -> None:
        try:
            node_module.node_main(
                NodeSpec(spec, agent, RUN, "tcp/127.0.0.1:1", (), Faults()), pipes[agent], stop
            )
        except BaseException as exc:  # noqa: BLE001 - the test's thread raises it
            errors.append(exc)

    threads = [threading.Thread(target=main, args=(a,), daemon=True) for a in live]
    for thread in threads:
        thread.start()
    return pipes, threads, errors


def _joined(stop, threads, errors) -> None:
    stop.set()
    for thread in threads:
        thread.join(timeout=10)  # a node sees `stop` within 0.2 s (its heartbeat wait)
        assert not thread.is_alive()
    if errors:
        raise errors[0]


def _run(scenario, bus):
    """A run of `world_main` on this thread and `node_main` of every agent on threads.

    Returns the world's report, its ticks, and per agent the node's step reports and its
    final report.
    """
    ids = [a.id for a in scenario.agents]
    stop = threading.Event()
    pipes, threads, errors = _nodes(scenario, ids, stop)
    world_pipe = Pipe()
    spec = WorldSpec(scenario.model_dump(mode="json"), RUN, "tcp/127.0.0.1:1", Faults())
    try:
        with _watchdog() as interrupt:
            world_module.world_main(
                spec, world_pipe, SimpleNamespace(value=0.0), [1] * len(ids), interrupt
            )
    finally:
        _joined(stop, threads, errors)
    *ticks, report = world_pipe.sent
    assert world_pipe.closed and isinstance(report, WorldReport)
    nodes = {}
    for a, pipe in pipes.items():
        *steps, final = pipe.sent
        assert pipe.closed and isinstance(final, NodeReport)
        nodes[a] = (steps, final)
    return report, ticks, nodes


def test_the_world_and_nodes_in_barrier_mode_fly_the_lockstep_run(bus):
    scenario = load_scenario(CROSSING, FAST)
    lockstep = run_scenario(scenario).rollout
    report, ticks, nodes = _run(scenario, bus)
    assert report.started and report.exit_status is lockstep.exit_status
    assert lockstep.exit_status is ExitStatus.GOAL_REACHED
    assert report.times == pytest.approx(lockstep.times, abs=1e-12)
    n = len(report.times)
    for a, states in lockstep.states.items():
        np.testing.assert_allclose(report.states[a], states, rtol=0, atol=1e-9)
        # Every period was stepped by the node, with the lockstep loop's command and plan.
        steps, final = nodes[a]
        assert len(steps) == n - 1 and final.steps == n - 1
        for s, lock in zip(steps, lockstep.steps[a], strict=True):
            assert s.agent_id == a and s.stale == ()
            np.testing.assert_allclose(s.step.result.command, lock.result.command, atol=1e-9)
            np.testing.assert_allclose(s.step.plan.positions, lock.plan.positions, atol=1e-9)
        clock = report.clocks[a]
        assert clock.commands == n - 1
        assert (clock.hold_periods, clock.barrier_timeouts, clock.deadline_misses) == (0, 0, 0)
        # What the node counted: no stale neighbour, no timeout, no dead time; the world's
        # odometry of every period and the neighbour's plans heard, its own ones sent.
        assert final.agent_id == a and final.stale_periods == {"a2" if a == "a1" else "a1": 0}
        assert (final.barrier_timeouts, final.dead_time_periods) == (0, 0)
        topics = final.topics
        assert topics["odom"]["received"] >= 2 * (n - 1)
        # (A node hears its own plans too: it subscribes to every agent's.)
        assert topics["plan"]["received"] == 2 * topics["plan"]["sent"] == 2 * (n - 1)
        assert topics["cmd"]["sent"] == n - 1
        assert topics["heartbeat"]["sent"] >= n - 1
    # Each process asked for its own session: its endpoints, the run's scenario, its name.
    assert sorted(args[3] for args in bus.configs) == ["a1", "a2", "world"]
    for listen, connect, given, _, run in bus.configs:
        assert (listen, tuple(connect), run) == ("tcp/127.0.0.1:1", (), RUN)
        assert given == scenario
    # The world's report: its process, and the plant's metrics, as lockstep measured them.
    assert report.pid == os.getpid()
    assert report.plant.keys() == lockstep.plant_report.keys() >= {"min_altitude_plant_m"}
    assert report.plant["min_altitude_plant_m"] == pytest.approx(
        lockstep.plant_report["min_altitude_plant_m"], abs=1e-9
    )
    assert report.pairs.keys() == lockstep.pairs.keys()
    for pair, metrics in lockstep.pairs.items():
        got = report.pairs[pair]
        assert got.point_to_shape == pytest.approx(metrics.point_to_shape, abs=1e-9)
        assert got.center_distance == pytest.approx(metrics.center_distance, abs=1e-9)
        assert got.collision_time is metrics.collision_time is None
    assert report.goal_times == pytest.approx(lockstep.goal_times, abs=1e-12)
    assert report.path_length == pytest.approx(lockstep.path_length, abs=1e-9)
    assert report.max_lag_s == 0.0  # barrier mode keeps no pace
    assert report.topics["cmd"]["received"] == 2 * (n - 1)
    assert report.topics["odom"]["sent"] == bus.put_count["odom"] >= 2 * n - 2
    # Each node's heartbeat after its last command may come after the world's report.
    heard = report.topics["heartbeat"]["received"]
    assert bus.put_count["heartbeat"] - 2 <= heard <= bus.put_count["heartbeat"]
    # One tick per period, carrying the states at its start, for the launcher's journal.
    assert [t.k for t in ticks] == list(range(n - 1))
    for tick in ticks:
        for a in lockstep.states:
            np.testing.assert_array_equal(tick.states[a], report.states[a][tick.k])
        assert tick.time_s == report.times[tick.k]
    # Odometry of every period for every robot, stamped with its period and plant time, and
    # saying whether the robot's command of the period before came (none before period 1).
    by_period = {(o.agent, o.seq): o for o in bus.odometry}
    for a in lockstep.states:
        for k in range(n - 1):
            odom = by_period[(a, k)]
            assert odom.stamp == pytest.approx(report.times[k], abs=1e-12)
            np.testing.assert_allclose(odom.state, report.states[a][k], rtol=0, atol=1e-12)
            assert odom.commanded == (k > 0)
    assert bus.put_count["cmd"] == bus.put_count["plan"] == 2 * (n - 1)


def test_a_barrier_run_whose_plans_come_late_waits_for_them_and_still_flies_lockstep(monkeypatch):
    # Each plan reaches the other node 30 ms after it was sent (the odometry and commands at
    # once): from period 1 on, a node must wait for its neighbour's plan of the period before.
    bus = patch_sessions(monkeypatch, bus=Bus(late_s={"plan": 0.03}))
    scenario = load_scenario(CROSSING, {**FAST, "sim.t_final": 2.0})
    lockstep = run_scenario(scenario).rollout
    report, _, nodes = _run(scenario, bus)
    for a, states in lockstep.states.items():
        np.testing.assert_allclose(report.states[a], states, rtol=0, atol=1e-9)
        steps, final = nodes[a]
        assert [s.stale for s in steps] == [()] * len(steps)
        assert final.barrier_timeouts == 0
        for s, lock in zip(steps, lockstep.steps[a], strict=True):
            np.testing.assert_allclose(s.step.plan.positions, lock.plan.positions, atol=1e-9)


def test_a_dead_agents_robot_brakes_to_rest_in_barrier_mode_without_holding_the_others_up(bus):
    scenario = load_scenario(CROSSING, {**FAST, "sim.t_final": 2.0})
    stop = threading.Event()
    pipes, threads, errors = _nodes(scenario, ["a1"], stop)
    report = None
    try:
        with _watchdog() as interrupt:
            world = _world(scenario, bus, [1, 0], interrupt)  # a2's process is dead
            report = _report(world)
            world.run(report, Pipe())
    finally:
        _joined(stop, threads, errors)
    assert report.exit_status is ExitStatus.TIME_LIMIT
    periods = len(report.times) - 1
    *steps, final = pipes["a1"].sent
    assert len(steps) == periods == final.steps
    # a1 heard no plan of a2's, so it predicted a2 at constant velocity from period 1 on.
    assert [s.stale for s in steps] == [()] + [("a2",)] * (periods - 1)
    assert final.stale_periods == {"a2": periods - 1}
    clock = report.clocks["a2"]
    assert (clock.commands, clock.hold_periods, clock.barrier_timeouts) == (0, periods, 0)
    assert report.clocks["a1"].commands == periods and report.clocks["a1"].hold_periods == 0
    # The robot of the dead controller is held by the model's braking law: it starts at rest,
    # so it stays where it is.
    np.testing.assert_allclose(report.states["a2"], [report.states["a2"][0]] * (periods + 1))
    # Its odometry says that no command of its came.
    assert not any(o.commanded for o in bus.odometry if o.agent == "a2")


def test_a_barrier_that_times_out_counts_the_agent_and_brakes_its_robot():
    scenario = load_scenario(CROSSING, {**FAST, "runtime.barrier_timeout_s": 0.9})
    bus = Bus()
    world = _world(scenario, bus, [1, 1])
    world.states = world.plant.reset(seed=0)
    keys = Keys(RUN)
    _moving(world, "a2", 1.0)
    brake = world.dynamics.brake_input(world.states["a2"])
    bus.declare_publisher(keys.of("a1", "cmd")).put(
        encode(Command("a1", 0, 0.0, now_ns(), (1.0, 0.0, 0.0)))
    )
    began = time.monotonic()
    status = world._barrier_period(0)
    assert time.monotonic() - began >= 0.9  # it waited for a2 up to the timeout
    assert status is ExitStatus.RUNNING
    assert world.clocks["a2"].barrier_timeouts == 1 and world.clocks["a1"].barrier_timeouts == 0
    assert world.commanded == {"a1": True, "a2": False}
    assert (world.clocks["a1"].commands, world.clocks["a2"].hold_periods) == (1, 1)
    # a1 flew its command for the period; a2, moving at 1 m/s, the model's braking law at
    # the period's start (-2 m/s^2), held for the period as every input is in barrier mode.
    dt = scenario.mpc.dt
    assert brake[0] == pytest.approx(-2.0)
    assert world.states["a1"][3] == pytest.approx(1.0 * dt)
    assert world.states["a2"][3] == pytest.approx(1.0 + brake[0] * dt)
    # Odometry of period 0 went out again, once for each robot, after the first 0.5 s of
    # waiting (for late joiners and losses).
    assert bus.put_count["odom"] == 2
    assert {(o.agent, o.seq) for o in bus.odometry} == {("a1", 0), ("a2", 0)}


def test_a_command_of_another_models_width_is_dropped_and_counted_by_the_world():
    scenario = load_scenario(CROSSING, FAST)  # the double integrator: 3 inputs, 6 states
    bus = Bus()
    world = _world(scenario, bus, [1, 1])
    put = bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put
    row = ((0.0,) * 3,)
    put(encode(Command("a1", 0, 0.0, now_ns(), (0.0,) * 4)))
    # A plan of 7 states (the decoder makes its gains 3 x 7: they agree with its own rows).
    put(encode(Command("a1", 1, 0.1, now_ns(), (0.0,) * 3, row, ((0.0,) * 7,), ((0.0,) * 21,))))
    assert world.commands.stats.dropped_bad == {"wrong_shape": 1, "wrong_plan_shape": 1}
    assert world.commands.latest("a1") is None
    good = Command("a1", 3, 0.3, now_ns(), (0.0,) * 3, row, ((0.0,) * 6,), ((0.0,) * 18,))
    put(encode(good))
    assert world.commands.latest("a1") == good
    assert world.commands.stats.received == 1


# --- the paced clock (real-time factor > 0) ---

PACED = {**FAST, "sim.real_time_factor": 10.0}


def _paced_world(extra=None):
    scenario = load_scenario(CROSSING, {**PACED, **(extra or {})})
    bus = Bus()
    world = _world(scenario, bus, [1, 1])
    world.states = world.plant.reset(seed=0)
    return world, bus, scenario


def test_the_paced_period_is_cut_into_ticks_of_whole_plant_steps():
    scenario = load_scenario(CROSSING, PACED)  # dt 0.1 s, plant steps of 1 ms
    assert _ticks_per_period(scenario) == 5  # 20 ms ticks of 20 plant steps
    odd = load_scenario(CROSSING, {**PACED, "mpc.dt": 0.07})  # 70 plant steps
    assert _ticks_per_period(odd) == 2  # 35 ms ticks: 70 / 3 is not whole
    # 90 steps: 4 ticks would be nearest 20 ms, 90 / 4 is not whole, so 3 of 30 ms.
    assert _ticks_per_period(load_scenario(CROSSING, {**PACED, "mpc.dt": 0.09})) == 3
    # A period shorter than a tick is one tick.
    assert _ticks_per_period(load_scenario(CROSSING, {**PACED, "mpc.dt": 0.008})) == 1
    world, _, _ = _paced_world()
    assert world.ticks == 5 and world.plant.control_dt == pytest.approx(0.02)
    barrier = _world(load_scenario(CROSSING, FAST), Bus(), [1, 1])
    assert barrier.ticks == 1 and barrier.plant.control_dt == pytest.approx(0.1)


def test_the_paced_world_keeps_the_paced_clock_and_never_runs_ahead_of_it(monkeypatch):
    world, _, _ = _paced_world()
    wakes = []
    sleep_until = world_module._sleep_until

    def recorded(wall):
        wakes.append((wall, world.plant.time))
        sleep_until(wall)

    monkeypatch.setattr(world_module, "_sleep_until", recorded)
    start = time.monotonic()
    for k in range(3):
        world._paced_period(k, start, now_ns())
    # Each of the 15 ticks ends at wall time start + plant time / rtf (20 ms of plant time:
    # 2 ms of wall time at rtf 10), and the world waits for it.
    assert world.plant.time == pytest.approx(0.3)
    assert len(wakes) == 15
    for wall, plant_time in wakes:
        assert wall == pytest.approx(start + plant_time / 10.0, abs=1e-12)
    assert [t for _, t in wakes] == pytest.approx(0.02 * np.arange(1, 16))
    assert time.monotonic() - start >= 0.3 / 10.0


def test_sleep_until_waits_for_a_wall_time_ahead():
    began = time.monotonic()
    world_module._sleep_until(began + 0.02)
    assert time.monotonic() - began >= 0.02
    world_module._sleep_until(began - 1.0)  # in the past: returns (time.sleep would refuse)


def test_a_paced_world_that_falls_behind_reports_its_lag():
    # rtf 0.5: the paced clock started 1 s of wall time ago is 0.5 s of plant time ahead, and
    # the period's ticks (0.02 s of plant time each) cannot catch up: the largest lag is that
    # of the first tick, 0.5 - 0.02 s (and a little more for the wall time the ticks take).
    world, _, _ = _paced_world({"sim.real_time_factor": 0.5})
    world._paced_period(0, time.monotonic() - 1.0, now_ns())
    assert 0.47 < world.max_lag_s < 0.56
    assert world.plant.time == pytest.approx(0.1)


def _command(agent, k, ax, brake=False, states=(), gains=(), inputs=()):
    return Command(agent, k, 0.1 * k, now_ns(), (ax, 0.0, 0.0), inputs, states, gains, brake)


def test_a_command_is_played_with_its_feedback_on_the_state_at_the_periods_start():
    world, bus, scenario = _paced_world()
    dt = scenario.mpc.dt
    _moving(world, "a1", 0.5)
    start_state = world.states["a1"].copy()
    # Planned state at rest at the start, feedback u = u_0 + K (x - x_0) with K = -v_x / s.
    planned = tuple(map(float, start_state - np.array([0, 0, 0, 0.5, 0, 0])))
    gain = np.zeros((3, 6))
    gain[0, 3] = -1.0
    command = _command("a1", 0, 2.0, states=(planned,), gains=(tuple(map(float, gain.ravel())),),
                       inputs=((2.0, 0.0, 0.0),))  # fmt: skip
    bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put(encode(command))
    world._paced_period(0, time.monotonic(), now_ns())
    # u = 2 - 0.5 = 1.5 m/s^2 held for the whole period, not re-evaluated at every tick.
    assert world.states["a1"][3] == pytest.approx(0.5 + 1.5 * dt, abs=1e-9)


def test_a_braking_command_is_the_braking_law_applied_at_every_tick():
    world, bus, scenario = _paced_world()
    _moving(world, "a1", 1.0)
    expected = {a: s.copy() for a, s in world.states.items()}
    bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put(encode(_command("a1", 0, 0.0, brake=True)))
    world._paced_period(0, time.monotonic(), now_ns())
    # The same law on a plant of the same ticks: the braking input of each tick's state.
    tick = scenario.mpc.dt / world.ticks
    x = expected["a1"]
    for _ in range(world.ticks):  # the double integrator, exactly, under a held input
        u = world.dynamics.brake_input(x)
        x = np.concatenate([x[:3] + tick * x[3:] + 0.5 * tick**2 * u, x[3:] + tick * u])
    expected["a1"] = x
    np.testing.assert_allclose(world.states["a1"], expected["a1"], atol=1e-9)
    assert world.clocks["a1"].hold_periods == 0  # its own law, not the world's brake


def test_a_command_adopted_late_in_the_run_is_played_until_it_is_stale_and_not_before():
    world, bus, scenario = _paced_world()
    put = bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put
    start, start_ns = time.monotonic(), now_ns()
    for k in range(5):  # periods 0-4 on the world's brake (no command yet)
        world._paced_period(k, start, start_ns)
    assert world.clocks["a1"].hold_periods == 5
    put(encode(_command("a1", 5, 1.0)))
    velocities = []
    for k in range(5, 10):
        world._paced_period(k, start, start_ns)
        velocities.append(world.states["a1"][3])
    # Adopted at 0.5 s: played at 1 m/s^2 for 0.35 s (3.5 periods), then the brake.
    np.testing.assert_allclose(velocities[:3], [0.1, 0.2, 0.3], atol=1e-9)
    assert velocities[3] < 0.35 and velocities[4] < velocities[3]
    assert world.clocks["a1"].hold_periods == 5 + 2


def test_the_world_accounts_late_commands_against_the_paced_deadline():
    world, bus, scenario = _paced_world()
    put = bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put
    # The paced clock started 0.05 s of wall time ago: 0.5 s of plant time at rtf 10, so a
    # command for period 1 (deadline 0.2 s) comes 0.3 s late (and a little more, for the
    # wall time between these lines, times 10), one for period 7 is on time.
    start_ns = now_ns() - 50_000_000
    put(encode(_command("a1", 1, 0.0)))
    world._take_newest("a1", 1, start_ns)
    clock = world.clocks["a1"]
    assert (clock.commands, clock.late_commands) == (1, 1)
    lateness = clock.worst_lateness_s
    assert 0.3 <= lateness < 0.6
    world._take_newest("a1", 1, start_ns)  # the same command again: not counted twice
    assert clock.commands == 1
    put(encode(_command("a1", 7, 0.0)))
    world._take_newest("a1", 6, start_ns)  # not yet its period
    assert world.held["a1"].seq == 1
    world._take_newest("a1", 7, start_ns)
    assert world.held["a1"].seq == 7 and world.held_since["a1"] == world.plant.time
    assert (clock.commands, clock.late_commands) == (2, 1)
    assert clock.worst_lateness_s == lateness
    put(encode(_command("a1", 2, 0.0)))  # overtaken by the one of period 7: ignored
    world._take_newest("a1", 7, start_ns)
    assert world.held["a1"].seq == 7 and clock.commands == 2
    # Against a clock started 0.15 s ago, period 8's command (deadline 0.9 s) is late too.
    put(encode(_command("a1", 8, 0.0)))
    world._take_newest("a1", 8, now_ns() - 150_000_000)
    assert (clock.commands, clock.late_commands) == (3, 2)
    assert clock.worst_lateness_s > 0.55  # 1.5 s - 0.9 s, less the wall time since the put


def test_a_command_past_its_paced_deadline_is_a_miss_and_not_commanded():
    # At rtf 1 period 0's deadline is 0.1 s of wall time after the paced clock's start. A clock
    # started 150 ms before the commands came makes them 50 ms late (and on time if the
    # deadline were a period later).
    world, bus, _ = _paced_world({"sim.real_time_factor": 1.0})
    for agent in ("a1", "a2"):
        bus.declare_publisher(Keys(RUN).of(agent, "cmd")).put(encode(_command(agent, 0, 0.0)))
    world._paced_period(0, time.monotonic(), now_ns() - 150_000_000)
    assert world.commanded == {"a1": False, "a2": False}
    assert world.clocks["a1"].deadline_misses == world.clocks["a2"].deadline_misses == 1
    # A clock started as the command came: on time. No command from a live a2: a miss.
    world, bus, _ = _paced_world()
    bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put(encode(_command("a1", 0, 0.0)))
    world._paced_period(0, time.monotonic(), now_ns())
    assert world.commanded == {"a1": True, "a2": False}
    assert (world.clocks["a1"].deadline_misses, world.clocks["a2"].deadline_misses) == (0, 1)
    world.alive[1] = 0
    world._paced_period(1, time.monotonic(), now_ns())
    assert world.clocks["a2"].deadline_misses == 1  # a dead process misses no deadline
    assert world.clocks["a1"].deadline_misses == 1  # period 1's command never came
    assert world.commanded == {"a1": False, "a2": False}


def test_an_interrupted_world_ends_after_the_period_it_is_in():
    scenario = load_scenario(CROSSING, PACED)
    bus, interrupt = Bus(), threading.Event()
    plant_time = SimpleNamespace(value=0.0)
    spec = WorldSpec(scenario.model_dump(mode="json"), RUN, "tcp/127.0.0.1:1", Faults())
    world = _World(spec, bus, plant_time, [1, 1], interrupt)
    interrupt.set()  # the launcher asked before the first period ended
    report, pipe = _report(world), Pipe()
    world.run(report, pipe)
    assert report.exit_status is ExitStatus.INTERRUPTED
    assert report.times == pytest.approx([0.0, 0.1])
    assert plant_time.value == pytest.approx(0.1)  # shared with the launcher as it goes
    assert [tick.k for tick in pipe.sent] == [0]
    assert all(len(states) == 2 for states in report.states.values())
    # Odometry of period 0 only: nothing is published after the run ended.
    assert sorted((o.agent, o.seq) for o in bus.odometry) == [("a1", 0), ("a2", 0)]


# --- the lockstep loop, which the runs above are compared with ---


def _lockstep_parts(settings=None):
    from riskmpc.runner import build_agents, make_dynamics, make_plant

    scenario = load_scenario(CROSSING, {**FAST, **(settings or {})})
    dynamics = make_dynamics(scenario.model)
    agents, _ = build_agents(scenario, dynamics)
    return scenario, make_plant(scenario, dynamics), agents


def test_the_lockstep_loop_calls_its_hooks_each_period_and_ends_when_asked():
    from riskmpc.runtime.lockstep import run_closed_loop
    from riskmpc.types import Setting

    scenario, sim, agents = _lockstep_parts()
    steps, periods, asked = [], [], []

    def stop() -> bool:
        asked.append(len(steps))
        return len(steps) == 3

    rollout = run_closed_loop(
        sim,
        agents,
        Setting.DISTRIBUTED,  # no observation noise given: none
        on_step=lambda k, t: steps.append((k, t)),
        stop=stop,
        on_period=lambda k, t, states, outputs: periods.append((k, t, sorted(outputs))),
    )
    assert rollout.exit_status is ExitStatus.INTERRUPTED
    assert rollout.error == "stopped by SIGINT or SIGTERM"
    assert steps == [(1, pytest.approx(0.1)), (2, pytest.approx(0.2)), (3, pytest.approx(0.3))]
    assert periods == [(k, pytest.approx(0.1 * k), ["a1", "a2"]) for k in range(3)]
    assert asked == [1, 2, 3]  # after every period
    # The run's metrics are kept when it is stopped, as at any other end.
    assert len(rollout.times) == 4 and set(rollout.pairs) == {("a1", "a2")}
    assert rollout.path_length.keys() == {"a1", "a2"} and rollout.goal_times.keys() == {"a1", "a2"}
    assert "min_altitude_plant_m" in rollout.plant_report


def test_the_lockstep_loop_shows_the_neighbours_plans_only_in_the_distributed_setting():
    from riskmpc.prediction import NoNoise, SharedPlan
    from riskmpc.runtime.lockstep import _observe
    from riskmpc.types import Setting

    _, sim, _ = _lockstep_parts()
    states = sim.reset(seed=0)
    plans = {"a2": SharedPlan(4, np.zeros((11, 3)))}
    for setting, expected in ((Setting.DISTRIBUTED, 4), (Setting.DECENTRALIZED, None)):
        obs = _observe(5, "a1", states, sim, plans, setting, NoNoise())
        (neighbour,) = obs.neighbours
        assert obs.step == 5 and neighbour.id == "a2"
        assert (None if neighbour.plan is None else neighbour.plan.step) == expected


def test_run_scenario_hands_its_hooks_to_the_loop_and_times_the_run(monkeypatch):
    from riskmpc.runtime import lockstep

    scenario = load_scenario(CROSSING, FAST)
    steps, periods = [], []
    ticks = iter([50.0, 52.5])
    monkeypatch.setattr(lockstep.time, "perf_counter", lambda: next(ticks, 52.5))
    result = lockstep.run_scenario(
        scenario,
        on_step=lambda k, t: steps.append(k),
        stop=lambda: len(steps) == 2,
        on_period=lambda k, t, states, outputs: periods.append(k),
    )
    assert result.scenario is scenario and set(result.agents) == {"a1", "a2"}
    assert result.rollout.exit_status is ExitStatus.INTERRUPTED
    assert (steps, periods) == ([1, 2], [0, 1])
    assert result.wall_time_s == pytest.approx(2.5)
    assert result.runtime == {"runtime": "lockstep"}


def test_a_command_for_a_later_period_waits_for_its_period_and_does_not_hide_this_ones():
    """An agent that plans ahead (dead-time compensation) sends period 1's command during
    period 0: the world plays period 0's command in period 0 and counts it on time."""
    world, bus, scenario = _paced_world({"sim.real_time_factor": 1.0})
    put = bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put
    start_ns = now_ns() - 50_000_000  # 50 ms into period 0 (0.1 s of wall time at rtf 1)
    put(encode(_command("a1", 0, 1.0)))
    put(encode(_command("a1", 1, -1.0)))
    world._paced_period(0, time.monotonic(), start_ns)
    assert world.states["a1"][3] == pytest.approx(1.0 * scenario.mpc.dt)
    assert world.commanded["a1"] and world.clocks["a1"].deadline_misses == 0
    assert world.held["a1"].seq == 0


def test_the_world_mirrors_its_odometry_to_ros2_when_the_run_asks(monkeypatch):
    mirrors = []

    class Mirror:
        def __init__(self, *args) -> None:
            self.args, self.published = args, []
            mirrors.append(self)

        def publish(self, topic, message) -> bool:
            self.published.append((topic, message))
            return True

    monkeypatch.setattr(world_module, "mirror_for", Mirror)
    scenario = load_scenario(CROSSING, {**FAST, "runtime.ros2": True})
    bus = Bus()
    world = _world(scenario, bus, [1, 1])
    (mirror,) = mirrors
    assert mirror.args == (bus, scenario, world.dynamics, "world")
    world.states = world.plant.reset(seed=0)
    world.publish(0)
    assert [(t, m.agent, m.seq) for t, m in mirror.published] == [
        ("odom", "a1", 0),
        ("odom", "a2", 0),
    ]
    assert world.out.stats["ros2_odom"].sent == world.out.stats["odom"].sent == 2


def test_every_barrier_timeout_of_an_agent_is_counted():
    scenario = load_scenario(CROSSING, {**FAST, "runtime.barrier_timeout_s": 0.2})
    world = _world(scenario, Bus(), [1, 1])
    world.states = world.plant.reset(seed=0)
    for k in range(2):  # neither agent ever commands
        world._barrier_period(k)
    assert world.clocks["a1"].barrier_timeouts == world.clocks["a2"].barrier_timeouts == 2


def test_a_delay_fault_holds_each_command_back_from_the_world():
    scenario = load_scenario(CROSSING, FAST)
    bus = Bus()
    world = _world(scenario, bus, [1, 1], faults=Faults(delay_s=0.05))
    bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put(encode(_command("a1", 0, 1.0)))
    assert world.commands.latest("a1") is None  # not yet visible
    time.sleep(0.08)
    assert world.commands.latest("a1").seq == 0


def test_the_paced_deadline_is_a_period_of_the_paced_clock_at_any_real_time_factor():
    # At rtf 2 period 0's deadline is 50 ms of wall time after the paced clock's start: a
    # command 80 ms after it is late (it would be on time by the plant's 100 ms).
    world, bus, _ = _paced_world({"sim.real_time_factor": 2.0})
    bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put(encode(_command("a1", 0, 0.0)))
    world._paced_period(0, time.monotonic(), now_ns() - 80_000_000)
    assert world.commanded["a1"] is False and world.clocks["a1"].deadline_misses == 1


def test_a_paced_period_in_which_the_run_ends_stops_there_and_still_keeps_its_books(monkeypatch):
    world, _, _ = _paced_world()
    step = world.plant.step
    ticks = []

    def ending(commands):
        ticks.append(commands)
        states, status, info = step(commands)
        return states, (ExitStatus.COLLISION if len(ticks) == 2 else status), info

    monkeypatch.setattr(world.plant, "step", ending)
    status = world._paced_period(0, time.monotonic(), now_ns())
    assert status is ExitStatus.COLLISION and len(ticks) == 2 < world.ticks
    # Neither agent commanded: both braked, and both missed the period's deadline.
    assert world.clocks["a1"].deadline_misses == world.clocks["a2"].deadline_misses == 1
    assert world.clocks["a1"].hold_periods == world.clocks["a2"].hold_periods == 1


def test_a_command_that_comes_during_the_last_tick_is_adopted_in_its_period(monkeypatch):
    world, bus, _ = _paced_world()
    put = bus.declare_publisher(Keys(RUN).of("a1", "cmd")).put
    sleep_until = world_module._sleep_until
    wakes = []

    def command_at_the_last_tick(wall):
        wakes.append(wall)
        if len(wakes) == world.ticks:
            put(encode(_command("a1", 0, 1.0)))
        sleep_until(wall)

    monkeypatch.setattr(world_module, "_sleep_until", command_at_the_last_tick)
    start, start_ns = time.monotonic(), now_ns()
    world._paced_period(0, start, start_ns)
    # It was not played (it came after the last input), but it is a1's command of period 0,
    # counted (its lateness taken against the paced clock's start).
    assert world.held["a1"].seq == 0 and world.clocks["a1"].commands == 1
    assert world.clocks["a1"].hold_periods == 1  # the period was flown on the brake
    assert world.held_since["a1"] == pytest.approx(world.plant.time)
