"""Numerical simulator and the closed loop."""

from riskmpc.sim.loop import Rollout, run_closed_loop
from riskmpc.sim.simulator import NumericalSimulator, PairMetrics, StepInfo

__all__ = ["NumericalSimulator", "PairMetrics", "Rollout", "StepInfo", "run_closed_loop"]
