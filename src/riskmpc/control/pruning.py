"""Neighbour pruning: constraints only for the neighbours that can come within reach.

A neighbour whose predicted shapes stay far from the agent cannot constrain the plan, yet its
DR-CVaR constraint costs N_s + 8 variables and N_s + 3 rows per step (for boxes).
`PrunedController` solves with the neighbours that pass a reach test and then *verifies* the plan
against every pruned one with a sufficient condition of the paper's constraint; a neighbour that
fails is added and the problem solved again. The reach test only decides what is cheap; safety
rests on the check.

The check: the loss l(w) = d_min - dist(z_i, O_j + z_j + w) is 1-Lipschitz in the error w, so
over the type-1 Wasserstein ball of radius theta around the samples (Euclidean ground metric)

    sup_P CVaR_{1-alpha}^P[l] <= CVaR_emp[l] + theta / alpha <= max_n l(w_hat_n) + theta / alpha

(Kantorovich-Rubinstein bound on E[(l - t)^+] inside the CVaR's infimum over t). Hence
dist(z_i, O_j + z_j + w_hat_n) >= d_min + theta / alpha for every sample satisfies the paper's
eq. drcvar_final, with any support (a smaller support only shrinks the sup). The nominal error
w = 0 is checked too, which covers the deterministic constraint (theta = 0). Distances are
bounded below by the largest face distance max_k (a_k^T (z_i - z_j - w) - b_k) / ||a_k||,
exact off edges and corners and never larger than the true distance.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.control.mpc import ControlResult, MPCController
from riskmpc.types import FloatArray, SolveStatus

__all__ = ["PrunedController", "clearance"]


def clearance(
    positions: FloatArray,
    forecast: NeighbourForecast,
    theta: float,
    alpha: float,
    d_min: float,
) -> FloatArray:
    """Per horizon step, a lower bound of the slack of the sufficient condition above [m].

    Args:
        positions: The agent's positions z_i(k+l|k), l = 1..T, (T, 3) [m].
        forecast: The neighbour's predictions, shape and error samples.
        theta, alpha, d_min: As given to the constraints (theta = 0 for deterministic).

    Returns:
        (T,) values of min_w LB dist(z_i(l), O_j + z_j(l) + w) - d_min - theta_l / alpha over
        w in {0} and the samples with positive weight; all >= 0 means the constraint holds.
    """
    positions = np.asarray(positions, dtype=float)
    norms = np.linalg.norm(forecast.A, axis=1)

    def face_bound(rel: FloatArray) -> FloatArray:
        """Largest signed distance to a face plane, (..., 3) -> (...)."""
        return ((rel @ forecast.A.T - forecast.b) / norms).max(axis=-1)

    nominal = face_bound(positions - forecast.centers)  # (T,)
    shifted = face_bound((positions - forecast.centers)[:, None, :] - forecast.samples)  # (T, N_s)
    worst = np.minimum(nominal, np.where(forecast.weights > 0, shifted, np.inf).min(axis=1))
    # The warm-up rule of `effective_samples`: a step without samples gets theta = 0.
    theta_l = np.where(forecast.weights.sum(axis=1) > 0, theta, 0.0)
    return worst - d_min - theta_l / alpha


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
    def dynamics(self):
        return self._full.dynamics

    @property
    def config(self):
        return self._full.config

    @property
    def constraint(self):
        return self._full.constraint

    def controller_for(self, k: int) -> MPCController:
        """The controller with slots for k neighbours (built on first use)."""
        if k not in self._controllers:
            self._controllers[k] = self._build(k)
        return self._controllers[k]

    def reset(self) -> None:
        for controller in self._controllers.values():
            controller.reset()
        self._active = None

    def _within_reach(
        self, x0: FloatArray, neighbours: Sequence[NeighbourForecast], theta, alpha, d_min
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

    def step(
        self,
        x0: FloatArray,
        goal_state: FloatArray,
        neighbours: list[NeighbourForecast],
        theta: float,
        alpha: float,
        d_min: float,
    ) -> ControlResult:
        """As `MPCController.step`; the result names the neighbours that were constrained."""
        if len(neighbours) != self.n_neighbours:
            raise ValueError(f"expected {self.n_neighbours} neighbours, got {len(neighbours)}")
        active = self._within_reach(x0, neighbours, theta, alpha, d_min)
        spent, resolves = 0.0, 0
        while True:
            controller = self._switch(active)
            before = controller.snapshot()
            result = controller.step(
                x0, goal_state, [neighbours[j] for j in active], theta, alpha, d_min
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
