"""An agent: predictor + error banks + controller; observation in, command and plan out."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from riskmpc.calibrated import CalibratedRadius
from riskmpc.config import RiskConfig
from riskmpc.constraints import NeighbourForecast
from riskmpc.control.protocol import Controller, ControlResult, PeriodProblem
from riskmpc.dynamics import Dynamics
from riskmpc.prediction import (
    ErrorBank,
    NeighbourTrack,
    Noise,
    NoNoise,
    Predictor,
    SharedPlan,
)
from riskmpc.types import FloatArray, Mode

__all__ = ["Agent", "AgentStep", "NeighbourObservation", "Observation", "Sighting"]


@dataclass(frozen=True)
class NeighbourObservation:
    """What agent i perceives of neighbour j at one step (possibly noisy)."""

    id: str
    position: FloatArray  # [m], (3,)
    velocity: FloatArray  # [m/s], (3,)
    yaw: float  # [rad]
    shape_size: FloatArray  # box side lengths [m], (3,)
    plan: SharedPlan | None = None  # j's last broadcast plan (distributed setting)

    @classmethod
    def perceived(
        cls,
        neighbour_id: str,
        x: FloatArray,
        dynamics: Dynamics,
        shape_size: Sequence[float],
        noise: Noise,
        plan: SharedPlan | None = None,
        position: FloatArray | None = None,
        step: int = 0,
    ) -> NeighbourObservation:
        """What the robot perceives of a neighbour in state x (n_x,): its position (or
        `position`, e.g. extrapolated) and velocity through `noise` (position first: both
        runtimes draw the same stream), its yaw, its shape and its plan."""
        where = x[dynamics.position_index] if position is None else position
        return cls(
            id=neighbour_id,
            position=noise.perturb(where, step),
            velocity=noise.perturb(x[dynamics.velocity_index], step),
            yaw=dynamics.yaw(x),
            shape_size=np.asarray(shape_size, float),
            plan=plan,
        )


@dataclass(frozen=True)
class Sighting:
    """A neighbour as a runtime has it at hand, before perception: its id, its state x (n_x,),
    its box side lengths [m] (3,), its last plan (distributed setting) and, when it is seen
    elsewhere than at x's position (e.g. extrapolated over a message's age), that position [m]."""

    id: str
    state: FloatArray
    shape_size: Sequence[float]
    plan: SharedPlan | None = None
    position: FloatArray | None = None


@dataclass(frozen=True)
class Observation:
    """Everything agent i receives at control step `step`."""

    step: int
    state: FloatArray  # own state, (n_x,)
    neighbours: tuple[NeighbourObservation, ...]

    @classmethod
    def perceived(
        cls,
        step: int,
        state: FloatArray,
        sightings: Iterable[Sighting],
        dynamics: Dynamics,
        noise: Noise,
    ) -> Observation:
        """The observation of step `step` in either runtime: the own state (n_x,) and every
        sighting through `noise` (`NeighbourObservation.perceived`), in the order given."""
        return cls(
            step,
            state,
            tuple(
                NeighbourObservation.perceived(
                    s.id, s.state, dynamics, s.shape_size, noise, s.plan, s.position, step=step
                )
                for s in sightings
            ),
        )


@dataclass(frozen=True)
class AgentStep:
    """One control period's output of an agent.

    Attributes:
        result: The controller's result (command, plan, status, timing, solve record).
        plan: The plan to broadcast, positions at steps k..k+T.
        forecasts: Per neighbour, the data the constraints were given.
        errors: Per neighbour, the q-step errors recorded this step, (T, 3), NaN where none.
        theta: The Wasserstein radius given to the controller [m] (0 in deterministic mode):
            one number, or one per step l (the calibrated radius), (T,).
        alpha: The CVaR level given to the controller.
        d_min: The safety margin given to the controller [m].
        goal_state: The reference state x_ref the controller tracked, (n_x,).
        active: The neighbours with constraints this step (all of them unless the controller
            chose: pruned, or far on the halfspace path), in the agent's order.
    """

    result: ControlResult
    plan: SharedPlan
    forecasts: dict[str, NeighbourForecast]
    errors: dict[str, FloatArray]
    theta: float | FloatArray
    alpha: float
    d_min: float
    goal_state: FloatArray
    active: tuple[str, ...] = ()

    @property
    def constrained_neighbours(self) -> int:
        """Neighbours (and static obstacles) with constraints in this step's solve."""
        active = self.result.active_neighbours
        return len(self.forecasts) if active is None else len(active)


class Agent:
    """Runs the observe -> predict -> learn errors -> solve chain of one robot.

    Args:
        agent_id: Name.
        controller: The agent's MPC for `len(neighbour_ids)` neighbours (pruned or not).
        goal_state: Reference state x_ref [SI], (n_x,).
        neighbour_ids: The neighbours, in the controller's slot order.
        predictor: Predicts each neighbour's positions over the horizon.
        risk: alpha, theta, N_s, d_min (theta is ignored in deterministic mode).
        prediction_noise: Perturbs the predicted positions (paper Sec. III-C); NoNoise by default.
        learn_without_plan: Whether predictions made without a shared plan enter the error
            banks. False in the distributed setting: before the first plan arrives the
            predictor's constant-velocity stand-in says nothing about plan-following errors.
    """

    def __init__(
        self,
        agent_id: str,
        controller: Controller,
        goal_state: FloatArray,
        neighbour_ids: list[str],
        predictor: Predictor,
        risk: RiskConfig,
        prediction_noise: Noise | None = None,
        learn_without_plan: bool = True,
        calibrated: CalibratedRadius | None = None,
    ) -> None:
        self.id = agent_id
        self.controller = controller
        self.goal_state = np.asarray(goal_state, dtype=float)
        self.neighbour_ids = list(neighbour_ids)
        self.predictor = predictor
        self.risk = risk
        self.prediction_noise = prediction_noise if prediction_noise is not None else NoNoise()
        self.learn_without_plan = learn_without_plan
        self.calibrated = calibrated
        T = controller.config.horizon
        self._banks = {j: ErrorBank(T, risk.n_samples) for j in self.neighbour_ids}

    @property
    def horizon(self) -> int:
        return self.controller.config.horizon

    def _forecast(
        self, step: int, nbr: NeighbourObservation
    ) -> tuple[NeighbourForecast, FloatArray]:
        T, dt = self.horizon, self.controller.config.dt
        track = NeighbourTrack(step, nbr.position, nbr.velocity, nbr.plan)
        predicted = np.array(self.predictor.predict(track, T, dt), dtype=float)
        # Both robots build their reciprocal half-space from j's plan as j shared it (no
        # prediction noise), or from j's present position when no plan is at hand.
        plan = predicted[1:].copy() if nbr.plan is not None else np.tile(nbr.position, (T, 1))
        predicted[1:] = self.prediction_noise.perturb(predicted[1:], step)
        bank = self._banks[nbr.id]
        learn = nbr.plan is not None or self.learn_without_plan
        bank.update(step, nbr.position, predicted if learn else None)
        samples, weights = bank.as_arrays()
        forecast = NeighbourForecast.of_box(
            predicted[1:], nbr.shape_size, nbr.yaw, samples, weights, plan
        )
        return forecast, bank.last_errors

    def step(self, obs: Observation) -> AgentStep:
        """One control period: predict the neighbours, update the error banks, solve."""
        by_id = {n.id: n for n in obs.neighbours}
        forecasts, errors = {}, {}
        for j in self.neighbour_ids:
            forecasts[j], errors[j] = self._forecast(obs.step, by_id[j])
        theta: float | FloatArray = self.risk.theta if self.risk.mode is Mode.DRCVAR else 0.0
        if self.calibrated is not None:
            seen = {n.id: (n.position, n.yaw, n.shape_size) for n in obs.neighbours}
            self.calibrated.update(obs.step, seen)
            theta = self.calibrated.theta.copy()
        result = self.controller.step(
            PeriodProblem(
                obs.state,
                self.goal_state,
                [forecasts[j] for j in self.neighbour_ids],
                theta=theta,
                alpha=self.risk.alpha,
                d_min=self.risk.d_min,
            )
        )
        positions = result.states[:, self.controller.dynamics.position_index]
        if self.calibrated is not None:
            self.calibrated.record(obs.step, positions, forecasts)
        n = len(self.neighbour_ids)
        chosen = result.active_neighbours
        active = tuple(
            self.neighbour_ids
            if chosen is None
            else (self.neighbour_ids[j] for j in chosen if j < n)
        )
        # Keep the data the controller says (in a swarm, the near neighbours': every
        # neighbour's data would fill the memory of a run; the far ones are in its record).
        if result.full_neighbours is not None:
            kept = [self.neighbour_ids[j] for j in result.full_neighbours if j < n]
            forecasts = {j: forecasts[j] for j in kept}
            errors = {j: errors[j] for j in kept}
        return AgentStep(
            result,
            SharedPlan(obs.step, positions.copy()),
            forecasts,
            errors,
            theta if np.ndim(theta) else float(theta),
            self.risk.alpha,
            self.risk.d_min,
            self.goal_state,
            active,
        )
