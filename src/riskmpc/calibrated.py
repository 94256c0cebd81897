"""A calibrated Wasserstein radius: theta per horizon step l, adapted online so that alpha holds.

Measured out of sample (docs/results.md, "What α means in practice"), the paper's promise
P(F > 0) <= alpha holds for the first steps of a plan and fails for the far ones: the errors
learned from earlier plans do not describe how much a neighbour's plan will still change. The
robot sees its own such failures l periods after each plan: at step k the instance (plan made at
k - l, neighbour j, step l) has matured, with the loss

    F = d_min - dist(z_i(k|k-l) - z_j(k), O_j(k))

against where the robot now perceives j. `CalibratedRadius` raises theta_l after each
violation among the near-active instances (nominal slack at planning time below the band) and
lowers it slowly otherwise, the update of adaptive conformal inference (Gibbs & Candès, 2021):

    theta_l <- clip(theta_l + gamma * (violations_l - alpha * n_l), 0, theta_max),

so that the long-run violation rate at every l tracks alpha whenever a large enough theta_l
removes violations. Every plan is still certified, with the theta_l in force (eq. drcvar_final
with theta replaced by theta_l at step l); only the radius is chosen from data.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.geometry.polytope import yawed_box_distance
from riskmpc.types import FloatArray

__all__ = ["CalibratedRadius"]


@dataclass(frozen=True)
class _Planned:
    """What a period's plan is checked against when its steps mature."""

    step: int
    positions: FloatArray  # z_i(k+l|k), l = 1..T [m], (T, 3)
    slack: dict[str, FloatArray]  # per neighbour, the nominal slack at planning time [m], (T,)


class CalibratedRadius:
    """theta_l, l = 1..T, of one robot, from the realised losses of its own plans.

    Args:
        horizon: T.
        theta: The starting radius for every l [m] (the scenario's risk.theta).
        alpha: The CVaR level the rate should track.
        d_min: The safety margin [m].
        step_m: gamma, the change of theta_l per unit of (violation - alpha) [m].
        max_m: The largest theta_l [m].
        band_m: Near-active: nominal slack at planning time below this [m].
    """

    def __init__(
        self,
        horizon: int,
        theta: float,
        alpha: float,
        d_min: float,
        step_m: float,
        max_m: float,
        band_m: float,
    ) -> None:
        self.theta = np.full(horizon, float(theta))
        self.alpha, self.d_min = float(alpha), float(d_min)
        self.step_m, self.max_m, self.band_m = float(step_m), float(max_m), float(band_m)
        self._plans: deque[_Planned] = deque(maxlen=horizon)
        self.violations = np.zeros(horizon, int)  # counts over the run, per l
        self.instances = np.zeros(horizon, int)

    def update(self, step: int, seen: dict[str, tuple[FloatArray, float, FloatArray]]) -> None:
        """Score the instances that mature at `step` and adapt theta.

        Args:
            step: The control step k.
            seen: Per neighbour id, where it is now: (position [m] (3,), yaw [rad], box size
                [m] (3,)).
        """
        for plan in self._plans:
            l = step - plan.step  # noqa: E741 (the paper's step index)
            if not 1 <= l <= len(self.theta):
                continue
            near = [
                j for j, slack in plan.slack.items() if j in seen and slack[l - 1] < self.band_m
            ]
            if not near:
                continue
            where = np.array([seen[j][0] for j in near], float)
            gaps = yawed_box_distance(
                (plan.positions[l - 1] - where)[:, None],
                np.array([[seen[j][1]] for j in near], float),
                np.array([seen[j][2] for j in near], float) / 2,
            )[:, 0]
            hits, n = int(np.sum(self.d_min - gaps > 0)), len(near)
            self.violations[l - 1] += hits
            self.instances[l - 1] += n
            change = self.step_m * (hits - self.alpha * n)
            self.theta[l - 1] = float(np.clip(self.theta[l - 1] + change, 0.0, self.max_m))

    def record(
        self, step: int, planned: FloatArray, forecasts: dict[str, NeighbourForecast]
    ) -> None:
        """Keep the plan made at `step` (positions l = 0..T, (T+1, 3)) with the nominal slack
        of each neighbour's instance against the robot's own prediction of it."""
        positions = np.asarray(planned, float)[1:]
        slack = {}
        for j, f in forecasts.items():
            if f.frame is None:
                continue  # not a box: the measurement needs the box distance
            yaw = float(np.arctan2(f.frame.rotation[1, 0], f.frame.rotation[0, 0]))
            T = len(positions)
            gaps = yawed_box_distance(
                (positions - f.centers)[None], np.full((1, T), yaw), f.frame.half[None]
            )[0]
            slack[j] = gaps - self.d_min
        self._plans.append(_Planned(step, positions, slack))
