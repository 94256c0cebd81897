"""Collision constraints: deterministic dual distance and DR-CVaR (R^3 or polyhedral support)."""

from riskmpc.constraints.base import (
    CollisionConstraint,
    NeighbourData,
    NeighbourForecast,
    NeighbourSymbols,
    effective_samples,
)
from riskmpc.constraints.deterministic import DeterministicConstraint, dual_certificate
from riskmpc.constraints.dr_cvar import DRCVaRConstraint, PolyhedralDRCVaRConstraint

__all__ = [
    "CollisionConstraint",
    "DRCVaRConstraint",
    "DeterministicConstraint",
    "NeighbourData",
    "NeighbourForecast",
    "NeighbourSymbols",
    "PolyhedralDRCVaRConstraint",
    "dual_certificate",
    "effective_samples",
]
