"""Dead-time compensation of an agent process: plan for the period its command will act in.

A command computed from the odometry of period k reaches the world after the odometry's own
delay, the agent's compute time and the command's delay. When that dead time is a sizeable part
of the period (`runtime.delay_compensation_fraction`), the agent plans for period k + m
instead, m = ceil(dead time / dt): it predicts its own state at t_{k+m} through its MPC model
under the commands it has already sent for periods k .. k+m-1 (the world applies a command for
period j from t_j on, never earlier), extrapolates its neighbours to t_{k+m} at constant
velocity, and stamps the command for period k + m. This is the classic Smith-predictor
arrangement of networked control. m never decreases within a run, so that the periods the agent
plans for (and learns its prediction errors at) only move forward.

The odometry's delay is measured from its wall send stamp (the same host's clock, or clocks
kept in sync across machines); the command's delay is taken to be the same (a symmetric link).
"""

from __future__ import annotations

import math

import numpy as np

from riskmpc.dynamics import Dynamics, rk4_step
from riskmpc.types import FloatArray

__all__ = ["DeadTime"]

# Dead times of the last this many periods set m, through their 90th percentile: a lone slow
# period (a first solve, a burst of load) does not delay every later command by a period.
_WINDOW = 20
_PERCENTILE = 90.0


class DeadTime:
    """How many periods ahead an agent plans, and its own state there.

    Args:
        dynamics: The agent's MPC model.
        dt: Control period [s].
        fraction: Dead time [share of dt] up to which the agent plans for the current period
            (m = 0), as the lockstep loop does; None: never compensate.
        max_periods: Largest m (a longer dead time is compensated only this far: predicting
            further through the model would be worth little).
    """

    def __init__(
        self, dynamics: Dynamics, dt: float, fraction: float | None, max_periods: int
    ) -> None:
        self.dynamics, self.dt, self.fraction = dynamics, dt, fraction
        self.max_periods = max_periods
        self.periods = 0  # m
        self.largest_s = 0.0  # the largest dead time measured [plant s]
        self._recent: list[float] = []
        self._sent: dict[int, FloatArray] = {}
        self._step = rk4_step(dynamics, dt)

    def update(self, latency_s: float, compute_s: float) -> int:
        """Account one period's odometry latency and compute time [plant s]; returns m."""
        dead = 2.0 * max(latency_s, 0.0) + max(compute_s, 0.0)
        self.largest_s = max(self.largest_s, dead)
        self._recent = [*self._recent[-(_WINDOW - 1) :], dead]
        if self.fraction is not None:
            typical = float(np.percentile(self._recent, _PERCENTILE))
            need = 0 if typical <= self.fraction * self.dt else math.ceil(typical / self.dt - 1e-9)
            self.periods = min(max(self.periods, need), self.max_periods)
        return self.periods

    def sent(self, period: int, command: FloatArray) -> None:
        """Remember the command sent for `period` (it acts from t_period on)."""
        self._sent[period] = np.asarray(command, float).copy()
        for old in [j for j in self._sent if j < period - 4 * max(self.periods, 1)]:
            del self._sent[old]

    def command_for(self, period: int, state: FloatArray) -> FloatArray:
        """What the world applies in `period`: the newest command sent for it or before.

        With none (the first periods of a run), the world brakes the robot.
        """
        earlier = [j for j in self._sent if j <= period]
        if not earlier:
            return self.dynamics.brake_input(state)
        return self._sent[max(earlier)]

    def predict(self, state: FloatArray, period: int) -> FloatArray:
        """The state at t_{period + m} from the state at t_period, through the MPC model."""
        x = np.asarray(state, float)
        for j in range(period, period + self.periods):
            x = np.asarray(self._step(x, self.command_for(j, x))).ravel()
        return x
