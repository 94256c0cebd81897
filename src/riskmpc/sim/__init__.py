"""Plants (the numerical simulator behind the `Plant` seam) and the lockstep closed loop."""

from riskmpc.sim.loop import Rollout, run_closed_loop
from riskmpc.sim.plant import Plant
from riskmpc.sim.simulator import NumericalSimulator, PairMetrics, StepInfo

__all__ = ["NumericalSimulator", "PairMetrics", "Plant", "Rollout", "StepInfo", "run_closed_loop"]
