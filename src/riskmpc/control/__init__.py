"""The MPC controller (NLP built once, warm-started, fallbacks) and its neighbour pruning."""

from riskmpc.control.mpc import ControlResult, MPCController, SolveRecord
from riskmpc.control.pruning import PrunedController

__all__ = ["ControlResult", "MPCController", "PrunedController", "SolveRecord"]
