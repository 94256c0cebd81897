"""The controllers: the halfspace path (certified half-space QPs, the default), the NLP
(built once, warm-started) with its neighbour pruning, and the certificate both answer to."""

from riskmpc.control.certificate import Certificate, InflatedForecasts, certify
from riskmpc.control.halfspace import HalfspaceController, Policy
from riskmpc.control.mpc import MPCController
from riskmpc.control.protocol import Controller, ControlResult, PeriodProblem, SolveRecord
from riskmpc.control.pruning import PrunedController

__all__ = [
    "Certificate",
    "ControlResult",
    "Controller",
    "HalfspaceController",
    "InflatedForecasts",
    "MPCController",
    "PeriodProblem",
    "Policy",
    "PrunedController",
    "SolveRecord",
    "certify",
]
