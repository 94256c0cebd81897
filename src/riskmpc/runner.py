"""From a validated scenario to the parts of a run: the model, the controllers, the agents and
the plant. The runtimes (`riskmpc.runtime`) build from here and run them."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from riskmpc.agent import Agent
from riskmpc.calibrated import CalibratedRadius
from riskmpc.config import ModelConfig, ObstacleConfig, RiskConfig, ScenarioConfig, solver_path
from riskmpc.constraints import (
    CollisionConstraint,
    DeterministicConstraint,
    DRCVaRConstraint,
    NeighbourForecast,
    PolyhedralDRCVaRConstraint,
)
from riskmpc.control.halfspace import HalfspaceController
from riskmpc.control.mpc import MPCController
from riskmpc.control.orca import OrcaController
from riskmpc.control.protocol import Controller
from riskmpc.control.pruning import PrunedController
from riskmpc.dynamics import FIREFLY, DoubleIntegrator, Dynamics, Quadrotor
from riskmpc.geometry import box
from riskmpc.prediction import (
    ConstantVelocityPredictor,
    Noise,
    NoNoise,
    Predictor,
    RandomNoise,
    SharedPlanPredictor,
)
from riskmpc.sim.plant import Plant
from riskmpc.sim.simulator import NumericalSimulator
from riskmpc.types import Mode, Setting, SolverPath

__all__ = [
    "build_agent",
    "build_agents",
    "make_constraint",
    "make_agent_controller",
    "make_controller",
    "make_dynamics",
    "make_plant",
    "make_predictor",
    "obstacle_forecast",
]


def make_dynamics(model: ModelConfig) -> Dynamics:
    """The robot model a scenario names."""
    if model.kind == "quadrotor":
        moments = (*FIREFLY.max_moment_nm[:2], model.max_yaw_moment)
        return Quadrotor(
            dataclasses.replace(FIREFLY, max_speed_mps=model.max_speed, max_moment_nm=moments)
        )
    return DoubleIntegrator(dim=3, max_accel=model.max_accel, max_speed=model.max_speed)


def make_constraint(risk: RiskConfig) -> CollisionConstraint:
    """The collision constraint for a risk setting (deterministic, DR-CVaR R^3 or polyhedral)."""
    if risk.mode is Mode.DETERMINISTIC:
        return DeterministicConstraint()
    if risk.support is not None:
        return PolyhedralDRCVaRConstraint(risk.n_samples, risk.support, risk.lambda_sharing)
    return DRCVaRConstraint(risk.n_samples, risk.lambda_sharing)


def make_plant(
    scenario: ScenarioConfig, dynamics: Dynamics, control_dt: float | None = None
) -> Plant:
    """The plant `sim.plant` names: the numerical model or MuJoCo hexacopters (an extra).

    Args:
        control_dt: How long each `step` holds its commands [s]; default the MPC's dt (the
            paced runtime steps in shorter ticks).
    """
    dt = scenario.mpc.dt if control_dt is None else control_dt
    if scenario.sim.plant == "mujoco":
        from riskmpc.sim.mujoco_plant import MujocoPlant

        return MujocoPlant(dynamics, scenario.agents, scenario.sim, dt, scenario.world)
    return NumericalSimulator(dynamics, scenario.agents, scenario.sim, dt, scenario.world)


def obstacle_forecast(obstacle: ObstacleConfig, horizon: int, n_samples: int) -> NeighbourForecast:
    """A static box as a neighbour that stays put and has no error samples (the warm-up rule
    then imposes the deterministic distance constraint, margin d_min)."""
    shape = box(obstacle.size, yaw=obstacle.yaw)
    return NeighbourForecast(
        np.tile(obstacle.center, (horizon, 1)),
        shape.A,
        shape.b,
        np.zeros((horizon, n_samples, 3)),
        np.zeros((horizon, n_samples)),
    )


def make_predictor(setting: Setting) -> Predictor:
    """Shared plans (distributed) or constant velocity (decentralized)."""
    if setting is Setting.DISTRIBUTED:
        return SharedPlanPredictor()
    return ConstantVelocityPredictor()


def make_controller(
    scenario: ScenarioConfig, dynamics: Dynamics, n_neighbours: int | None = None
) -> MPCController:
    """One agent's MPC with slots for n_neighbours (default: all the others)."""
    # The deterministic constraint reads no samples, but the slots keep the error bank's
    # arrays one shape in both modes (the audit record stores them either way).
    return MPCController(
        dynamics,
        scenario.mpc,
        scenario.solver,
        make_constraint(scenario.risk),
        n_neighbours=len(scenario.agents) - 1 if n_neighbours is None else n_neighbours,
        n_samples=scenario.risk.n_samples,
    )


def make_agent_controller(
    scenario: ScenarioConfig, dynamics: Dynamics, agent_id: str | None = None
) -> Controller:
    """The controller agent `agent_id` (default: the first) runs on the scenario's solver path.

    The halfspace path works on the nearest neighbours in full and certifies the others by a
    closed-form box bound (`riskmpc.control.neighbourhood`); with `mpc.reciprocal` each pair of
    robots also shares a plane, built from their shared plans (distributed) or present
    positions (decentralized). The NLP paths are pruned to the neighbours within reach unless
    disabled; the reach is how far the agent can fly within the horizon at its speed bound per
    axis.
    """
    mpc = scenario.mpc
    spec = next((a for a in scenario.agents if a.id == agent_id), scenario.agents[0])
    world = scenario.world
    if solver_path(scenario) is SolverPath.ORCA:
        return OrcaController(
            dynamics,
            mpc,
            spec.shape_size,
            scenario.risk.d_min,
            world.floor_z + world.floor_clearance,
            world.obstacles,
            max_speed=scenario.model.max_speed,
        )
    if solver_path(scenario) is SolverPath.HALFSPACE:
        basis = "plans" if scenario.prediction.setting is Setting.DISTRIBUTED else "positions"
        return HalfspaceController(
            dynamics,
            mpc,
            scenario.solver,
            len(scenario.agents) - 1,
            mode=scenario.risk.mode,
            floor_z=world.floor_z + world.floor_clearance,
            obstacles=tuple(
                obstacle_forecast(o, mpc.horizon, scenario.risk.n_samples) for o in world.obstacles
            ),
            own_size=np.asarray(spec.shape_size, float),
            reciprocal=basis if mpc.reciprocal else None,
        )
    reach = np.sqrt(3.0) * scenario.model.max_speed * mpc.horizon * mpc.dt
    return PrunedController(
        lambda k: make_controller(scenario, dynamics, k),
        len(scenario.agents) - 1,
        reach if mpc.prune_neighbours else None,
    )


def build_agent(scenario: ScenarioConfig, dynamics: Dynamics, agent_id: str) -> tuple[Agent, Noise]:
    """One agent and its observation-noise object, with the streams `build_agents` gives it.

    Agent n (in scenario order) draws observation noise from child 2n and prediction noise from
    child 2n+1 of `SeedSequence(scenario.seed)`, so an agent built alone (in its own process)
    draws exactly what it draws in the in-process loop.
    """
    ids = [a.id for a in scenario.agents]
    n = ids.index(agent_id)
    spec = scenario.agents[n]
    seed = scenario.seed
    obs_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2 * n,)))
    pred_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2 * n + 1,)))
    noise = scenario.noise
    shift = (
        None if noise.shift_at_s is None else math.ceil(noise.shift_at_s / scenario.mpc.dt - 1e-9)
    )
    observation_noise = (
        RandomNoise(
            noise.observation_std, obs_rng, noise.distribution, None, shift, noise.shift_factor
        )
        if noise.observation_std > 0
        else NoNoise()
    )
    bias = np.asarray(noise.prediction_bias, float)
    prediction_noise = (
        RandomNoise(
            noise.prediction_std, pred_rng, noise.distribution, bias, shift, noise.shift_factor
        )
        if noise.prediction_std > 0 or np.any(bias)
        else NoNoise()
    )
    agent = Agent(
        spec.id,
        make_agent_controller(scenario, dynamics, spec.id),
        dynamics.hover_state(np.asarray(spec.goal, float), spec.start_yaw),
        [j for j in ids if j != spec.id],
        make_predictor(scenario.prediction.setting),
        scenario.risk,
        prediction_noise,
        learn_without_plan=scenario.prediction.setting is not Setting.DISTRIBUTED,
        calibrated=_calibrated_radius(scenario),
    )
    return agent, observation_noise


def _calibrated_radius(scenario: ScenarioConfig) -> CalibratedRadius | None:
    risk = scenario.risk
    if risk.calibration == "off":
        return None
    radius = CalibratedRadius(
        scenario.mpc.horizon,
        risk.theta,
        risk.alpha,
        risk.d_min,
        risk.calibration_step,
        risk.calibration_max,
        risk.calibration_band,
    )
    if risk.calibration_start is not None:
        radius.theta[:] = risk.calibration_start
    return radius


def build_agents(
    scenario: ScenarioConfig, dynamics: Dynamics
) -> tuple[dict[str, Agent], dict[str, Noise]]:
    """Agents and their observation-noise objects, with independent seeded streams."""
    agents, observation_noise = {}, {}
    for spec in scenario.agents:
        agents[spec.id], observation_noise[spec.id] = build_agent(scenario, dynamics, spec.id)
    return agents, observation_noise
