"""Neighbour pruning: constraints only for the neighbours that can come within reach.

A neighbour whose predicted shapes stay far from the agent cannot constrain the plan, yet its
DR-CVaR constraint costs N_s + 8 variables and N_s + 3 rows per step (for boxes).
`PrunedController` solves with the neighbours that pass a reach test and then *verifies* the plan
against every pruned one with a sufficient condition of the paper's constraint; a neighbour that
fails is added and the problem solved again. The reach test only decides what is cheap; safety
rests on the check.

The check is `riskmpc.control.clearance.clearance`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import cast

import numpy as np

from riskmpc.config import MPCConfig
from riskmpc.constraints.base import CollisionConstraint, NeighbourForecast
from riskmpc.control.clearance import clearance
from riskmpc.control.mpc import MPCController
from riskmpc.control.protocol import ControlResult, PeriodProblem
from riskmpc.dynamics import Dynamics
from riskmpc.types import FloatArray, SolverPath, SolveStatus

__all__ = ["PrunedController"]


class PrunedController:
    """An MPC that imposes collision constraints only on the neighbours within reach.

    Args:
        build: Makes the controller with slots for k neighbours (called once per k, lazily).
        n_neighbours: Neighbours the agent has.
        reach_m: A neighbour is constrained when its predicted shapes come closer to the
            agent's current position than reach_m plus the margin; None disables pruning.
            A good value is how far the agent can fly within the horizon.
    """

    def __init__(
        self,
        build: Callable[[int], MPCController],
        n_neighbours: int,
        reach_m: float | None,
    ) -> None:
        if reach_m is not None and reach_m < 0:
            raise ValueError(f"reach_m must be >= 0 or None, got {reach_m}")
        self._build = build
        self.n_neighbours = n_neighbours
        self.reach_m = reach_m
        self._controllers: dict[int, MPCController] = {}
        self._active: tuple[int, ...] | None = None
        self._full = self.controller_for(n_neighbours)

    # The model and settings every slot count shares.
    @property
    def dynamics(self) -> Dynamics:
        return self._full.dynamics

    @property
    def config(self) -> MPCConfig:
        return self._full.config

    @property
    def constraint(self) -> CollisionConstraint:
        return self._full.constraint

    @property
    def solver_path(self) -> SolverPath:
        return self._full.solver_path

    def replay(self, audit: Mapping[str, FloatArray], step: int) -> ControlResult:
        """Solve recorded period `step` again on the NLP with slots for the neighbours that
        were not pruned there (`audit["active"]`; see `Controller.replay`)."""
        return self.controller_for(int(audit["active"][step].sum())).replay(audit, step)

    def controller_for(self, k: int) -> MPCController:
        """The controller with slots for k neighbours (built on first use)."""
        if k not in self._controllers:
            self._controllers[k] = self._build(k)
        return self._controllers[k]

    def reset(self) -> None:
        for controller in self._controllers.values():
            controller.reset()
        self._active = None

    def snapshot(self) -> tuple[tuple[int, ...] | None, dict[int, object]]:
        """The neighbours constrained last and each slot count's controller's state."""
        return self._active, {k: c.snapshot() for k, c in self._controllers.items()}

    def restore(self, state: object) -> None:
        """Continue from a `snapshot` (of this controller or one with the same settings): the
        slot counts it holds are built here if need be; those built since it start afresh."""
        active, states = cast("tuple[tuple[int, ...] | None, dict[int, object]]", state)
        for k, saved in states.items():
            self.controller_for(k).restore(saved)
        for k, controller in self._controllers.items():
            if k not in states:
                controller.reset()
        self._active = active

    def _within_reach(
        self,
        x0: FloatArray,
        neighbours: Sequence[NeighbourForecast],
        theta: float,
        alpha: float,
        d_min: float,
    ) -> tuple[int, ...]:
        if self.reach_m is None:
            return tuple(range(len(neighbours)))
        z = np.asarray(x0)[self.dynamics.position_index]
        here = np.tile(z, (self.config.horizon, 1))
        return tuple(
            j
            for j, nbr in enumerate(neighbours)
            if clearance(here, nbr, theta, alpha, d_min).min() < self.reach_m
        )

    def _switch(self, active: tuple[int, ...]) -> MPCController:
        controller = self.controller_for(len(active))
        if self._active is not None and active != self._active:
            previous = self.controller_for(len(self._active))
            old_slot = {j: n for n, j in enumerate(self._active)}
            controller.adopt(
                previous, {n: old_slot[j] for n, j in enumerate(active) if j in old_slot}
            )
        self._active = active
        return controller

    def step(self, problem: PeriodProblem) -> ControlResult:
        """As `MPCController.step`; the result names the neighbours that were constrained."""
        x0, neighbours = problem.x0, list(problem.neighbours)
        theta, alpha, d_min = problem.scalar_theta("NLP"), problem.alpha, problem.d_min
        if len(neighbours) != self.n_neighbours:
            raise ValueError(f"expected {self.n_neighbours} neighbours, got {len(neighbours)}")
        active = self._within_reach(x0, neighbours, theta, alpha, d_min)
        spent, resolves = 0.0, 0
        while True:
            controller = self._switch(active)
            before = controller.snapshot()
            result = controller.step(
                problem.with_neighbours([neighbours[j] for j in active]),
                fallback_check=neighbours,
            )
            result = dataclasses.replace(
                result,
                solve_time_s=result.solve_time_s + spent,
                active_neighbours=active,
                pruning_resolves=resolves,
            )
            if result.status is not SolveStatus.OK:
                return result
            plan = result.states[1:, self.dynamics.position_index]
            missed = [
                j
                for j in range(len(neighbours))
                if j not in active and clearance(plan, neighbours[j], theta, alpha, d_min).min() < 0
            ]
            if not missed:
                return result
            # The plan came close to a pruned neighbour: constrain it too and solve this period
            # again, from the same starting point.
            controller.restore(before)
            resolves += 1
            spent = result.solve_time_s
            active = tuple(sorted(active + tuple(missed)))
