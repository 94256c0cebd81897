"""riskmpc: data-driven distributionally robust CVaR MPC for safe multi-robot navigation."""

from riskmpc.config import ScenarioConfig, ScenarioError, load_scenario
from riskmpc.constraints import (
    DeterministicConstraint,
    DRCVaRConstraint,
    PolyhedralDRCVaRConstraint,
)
from riskmpc.control import ControlResult, MPCController
from riskmpc.dynamics import DoubleIntegrator, Quadrotor
from riskmpc.geometry import Polytope, box
from riskmpc.prediction import ConstantVelocityPredictor, ErrorBank, SharedPlanPredictor
from riskmpc.risk import empirical_cvar, worst_case_cvar
from riskmpc.runtime.lockstep import run_closed_loop, run_scenario
from riskmpc.runtime.result import Rollout
from riskmpc.sim import NumericalSimulator
from riskmpc.types import ExitStatus, LambdaSharing, Mode, Setting, SolveStatus

__version__ = "0.1.0"

__all__ = [
    "ConstantVelocityPredictor",
    "ControlResult",
    "DRCVaRConstraint",
    "DeterministicConstraint",
    "DoubleIntegrator",
    "ErrorBank",
    "ExitStatus",
    "LambdaSharing",
    "MPCController",
    "Mode",
    "NumericalSimulator",
    "PolyhedralDRCVaRConstraint",
    "Polytope",
    "Quadrotor",
    "Rollout",
    "ScenarioConfig",
    "ScenarioError",
    "Setting",
    "SharedPlanPredictor",
    "SolveStatus",
    "__version__",
    "box",
    "empirical_cvar",
    "load_scenario",
    "run_closed_loop",
    "run_scenario",
    "worst_case_cvar",
]
