"""The MPC controller: NLP built once, warm-started each period, solve status and fallbacks."""

from riskmpc.control.mpc import ControlResult, MPCController, SolveRecord

__all__ = ["ControlResult", "MPCController", "SolveRecord"]
