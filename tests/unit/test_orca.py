"""The ORCA baseline: RVO2's reciprocal velocity against an independent computation of the
velocity obstacle, and the crossing flown with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import require
from riskmpc.config import MPCConfig, load_scenario
from riskmpc.constraints import NeighbourForecast
from riskmpc.control.orca import OrcaController
from riskmpc.control.protocol import PeriodProblem
from riskmpc.dynamics import DoubleIntegrator
from riskmpc.records.metrics import summarize
from riskmpc.runtime.lockstep import run_scenario
from riskmpc.types import ExitStatus

pyrvo = require("pyrvo")

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


def _in_velocity_obstacle(v, p, radius, tau):
    """Whether relative velocities v (n, 2) lead to a collision within tau [s] of discs whose
    relative position is p (2,) and combined radius `radius`: min over t in [0, tau] of
    |p - v t| < radius (the closest point of a segment, in closed form)."""
    vv = np.einsum("nk,nk->n", v, v)
    t = np.clip(np.where(vv > 0, (v @ p) / np.where(vv > 0, vv, 1.0), 0.0), 0.0, tau)
    return np.linalg.norm(p - v * t[:, None], axis=1) < radius


def test_two_agents_head_on_take_half_of_the_smallest_escape_each():
    """ORCA's reciprocal rule (van den Berg et al. 2011): with one neighbour, the new velocity is
    v_A + u / 2, u the smallest change of the relative velocity that leaves the truncated velocity
    obstacle; u found here by a grid search over relative velocities, independent of RVO2."""
    tau, r, dt = 2.0, 0.5, 0.1
    p_a, p_b = np.array([-2.0, 0.0]), np.array([2.0, 0.3])
    v_a, v_b = np.array([1.0, 0.0]), np.array([-1.0, 0.0])
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(dt)
    sim.set_agent_defaults(10.0, 10, tau, tau, r, 2.0)
    a, b = sim.add_agent(tuple(p_a)), sim.add_agent(tuple(p_b))
    for agent, v in ((a, v_a), (b, v_b)):
        sim.set_agent_velocity(agent, tuple(v))
        sim.set_agent_pref_velocity(agent, tuple(v))
    sim.do_step()
    new_a = np.array(sim.get_agent_velocity(a).to_tuple())
    new_b = np.array(sim.get_agent_velocity(b).to_tuple())
    relative, where = v_a - v_b, p_b - p_a
    step = 5e-4
    grid = np.mgrid[-0.5:0.5:step, -0.5:0.5:step].reshape(2, -1).T + relative
    outside = grid[~_in_velocity_obstacle(grid, where, 2 * r, tau)]
    escape = outside[np.argmin(np.linalg.norm(outside - relative, axis=1))] - relative
    np.testing.assert_allclose(new_a, v_a + escape / 2, atol=2 * step)
    np.testing.assert_allclose(new_b, v_b - escape / 2, atol=2 * step)
    assert np.linalg.norm(escape) > 0.05  # the case is a real conflict


def _neighbour(position, velocity, T, dt):
    steps = np.arange(1, T + 1)[:, None] * dt
    centers = np.asarray(position) + steps * np.asarray(velocity)
    return NeighbourForecast.of_box(
        centers, [1.0, 1.0, 1.0], 0.0, np.zeros((T, 1, 3)), np.zeros((T, 1))
    )


def test_the_controller_flies_orcas_velocity_and_counts_what_the_robot_cannot_reach():
    """The controller hands RVO2 the robots as discs (box footprint plus d_min / 2), flies its
    velocity with the model's velocity loop, and counts a velocity change beyond one period's
    reach."""
    T, dt = 10, 0.1
    dyn = DoubleIntegrator(max_accel=2.0, max_speed=2.0)
    controller = OrcaController(dyn, MPCConfig(horizon=T, dt=dt), [1.0, 1.0, 1.0], 0.3, None)
    assert controller.radius == pytest.approx(np.sqrt(0.5) + 0.15)
    x0 = np.array([-2.0, 0.0, 1.0, 1.9, 0.0, 0.0])
    goal = np.array([4.0, 0.0, 1.0, 0, 0, 0])
    free = controller.step(PeriodProblem(x0, goal, [], 0.0, 0.1, 0.3))
    assert free.solver_status == "orca" and not free.failures
    # Alone, ORCA keeps the preferred 2 m/s; the loop closes the 0.1 m/s at 2.5 /s.
    np.testing.assert_allclose(free.command, [0.25, 0.0, 0.0], atol=1e-9)
    x0[3] = 1.0
    head_on = _neighbour([2.0, 0.1, 1.0], [-1.0, 0.0, 0.0], T, dt)
    result = controller.step(PeriodProblem(x0, goal, [head_on], 0.0, 0.1, 0.3))
    assert result.failures.get("orca_unreachable") == 1
    assert result.solver_status.startswith("orca:") and "unreachable" in result.solver_status
    assert result.states.shape == (T + 1, 6) and result.command[1] < 0  # it turns away (-y)


def test_the_crossing_flown_by_orca_reaches_its_goals_without_collision():
    scenario = load_scenario(CROSSING, {"risk.mode": "orca"})
    result = run_scenario(scenario)
    summary = summarize(result.rollout)
    assert result.rollout.exit_status is ExitStatus.GOAL_REACHED
    assert not summary["collision"] and summary["min_point_to_shape_m"] >= 0.3
    assert all(c.solver_path == "orca" for c in result.controllers.values())
    statuses = {s for a in summary["agents"].values() for s in a["solver_statuses"]}
    assert statuses <= {
        "orca",
        "orca:unreachable",
        "orca:infeasible",
        "orca:infeasible+unreachable",
    }
