"""Dead-time compensation of an agent process: plan for the period its command will act in.

A command computed from the odometry of period k reaches the world after the odometry's own
delay, the agent's compute time and the command's delay. When that dead time exceeds the period
(`runtime.delay_compensation`), the agent plans for period k + m instead, m = ceil(dead time /
dt). It predicts its own state at t_{k+m} through its MPC model under the commands it has
already sent for periods k .. k+m-1 (the world applies a command for period j from t_j on, never
earlier, and plays its planned inputs on while no newer one has come), extrapolates its
neighbours to t_{k+m} at constant velocity, and stamps the command for period k + m: the classic
Smith-predictor arrangement of networked control. The periods the agent plans for (and learns
its prediction errors at) only move forward: m shrinks only when the agent skips periods.

The odometry's delay is measured from its wall send stamp (the same host's clock, or clocks
kept in sync across machines); the command's delay is taken to be the same (a symmetric link).
"""

from __future__ import annotations

import math

import numpy as np

from riskmpc.dynamics import Dynamics, rk4_step
from riskmpc.types import FloatArray
from riskmpc.wire.messages import Command

__all__ = ["DeadTime", "played_input"]

# Dead times of the last this many periods set m, through their 90th percentile: a lone slow
# period (a first solve, a burst of load) does not delay every later command by a period.
_WINDOW = 20
_PERCENTILE = 90.0
# Periods measured before the agent compensates at all: the first ones, when every process
# starts solving at once, say little about the link.
_MIN_SAMPLES = 10


def played_input(
    dynamics: Dynamics, command: Command, period: int, state: FloatArray
) -> FloatArray:
    """The input a command sets for `period` at the robot's `state` then, within the bounds
    (the braking law at that state for a braking command).

    The world applies it and the agent predicts with it, so both play a command on alike.
    """
    if command.brake:
        return dynamics.brake_input(np.asarray(state, float))
    return np.clip(command.input_for(period, state), dynamics.u_lb, dynamics.u_ub)


class DeadTime:
    """How many periods ahead an agent plans, and its own state there.

    Args:
        dynamics: The agent's MPC model.
        dt: Control period [s].
        fraction: Dead time [share of dt] up to which the agent plans for the current period
            (m = 0), as the lockstep loop does; None: never compensate.
        max_periods: Largest m (a longer dead time is compensated only this far: predicting
            further through the model under held commands would be worth little).
    """

    def __init__(
        self, dynamics: Dynamics, dt: float, fraction: float | None, max_periods: int
    ) -> None:
        self.dynamics, self.dt, self.fraction = dynamics, dt, fraction
        self.max_periods = max_periods
        self.periods = 0  # m of the last period planned
        self.largest_periods = 0  # the largest m of the run
        self.largest_s = 0.0  # the largest dead time measured [plant s]
        self._recent: list[float] = []
        self._planned: int | None = None  # the last period planned for
        self._sent: dict[int, Command] = {}
        self._step = rk4_step(dynamics, dt)

    def plan_for(self, period: int, latency_s: float, compute_s: float) -> int:
        """The period to plan for, from the odometry of `period`; sets m.

        Args:
            period: k, the odometry's period.
            latency_s: The odometry's delay [plant s].
            compute_s: The previous period's compute time [plant s] (0 before the first).
        """
        dead = 2.0 * max(latency_s, 0.0) + max(compute_s, 0.0)
        self.largest_s = max(self.largest_s, dead)
        self._recent = [*self._recent[-(_WINDOW - 1) :], dead]
        need = 0
        if self.fraction is not None and len(self._recent) >= _MIN_SAMPLES:
            typical = float(np.percentile(self._recent, _PERCENTILE))
            if typical > self.fraction * self.dt:
                need = min(math.ceil(typical / self.dt - 1e-9), self.max_periods)
        target = period + need
        if self._planned is not None:
            target = max(target, self._planned + 1)
        self._planned = target
        self.periods = target - period
        self.largest_periods = max(self.largest_periods, self.periods)
        return target

    def sent(self, command: Command) -> None:
        """Remember a command sent (for period command.seq on)."""
        period = command.seq
        self._sent[period] = command
        for old in [j for j in self._sent if j < period - 4 * max(self.periods, 1)]:
            del self._sent[old]

    def command_for(self, period: int, state: FloatArray) -> FloatArray:
        """What the world applies in `period` from `state`: the newest command sent for it or
        before, played on to this period (`Command.input_for`, clipped to the input bounds).
        With none, the world brakes the robot.
        """
        earlier = [j for j in self._sent if j <= period]
        if not earlier:
            return self.dynamics.brake_input(state)
        return played_input(self.dynamics, self._sent[max(earlier)], period, state)

    def predict(self, state: FloatArray, period: int, ahead: int) -> FloatArray:
        """The state at t_{period + ahead} from the state at t_period, through the MPC model."""
        x = np.asarray(state, float)
        for j in range(period, period + ahead):
            x = np.asarray(self._step(x, self.command_for(j, x))).ravel()
        return x
