"""Robot models (continuous time, SI units) and their discretisation."""

from __future__ import annotations

from riskmpc.dynamics.base import Dynamics
from riskmpc.dynamics.double_integrator import DoubleIntegrator
from riskmpc.dynamics.integrators import Plant, rk4_step, simulate_zoh
from riskmpc.dynamics.params import FIREFLY, QuadrotorParams
from riskmpc.dynamics.quadrotor import Quadrotor

__all__ = [
    "FIREFLY",
    "DoubleIntegrator",
    "Dynamics",
    "Plant",
    "Quadrotor",
    "QuadrotorParams",
    "rk4_step",
    "simulate_zoh",
]
