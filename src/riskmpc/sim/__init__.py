"""The plants behind the `Plant` seam: the numerical simulator, the MuJoCo hexacopters, and the
collision metric and exit status they share (`monitor`)."""

from riskmpc.sim.plant import Plant
from riskmpc.sim.simulator import NumericalSimulator, PairMetrics, StepInfo

__all__ = ["NumericalSimulator", "PairMetrics", "Plant", "StepInfo"]
