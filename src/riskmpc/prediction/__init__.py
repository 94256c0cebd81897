"""Neighbour predictions z_j(k+l|k), their online error samples w^(q), and perception noise."""

from __future__ import annotations

from riskmpc.prediction.error_bank import ErrorBank
from riskmpc.prediction.noise import Noise, NoNoise, RandomNoise
from riskmpc.prediction.predictors import (
    ConstantVelocityPredictor,
    NeighbourTrack,
    Predictor,
    SharedPlan,
    SharedPlanPredictor,
)

__all__ = [
    "ConstantVelocityPredictor",
    "ErrorBank",
    "RandomNoise",
    "NeighbourTrack",
    "NoNoise",
    "Noise",
    "Predictor",
    "SharedPlan",
    "SharedPlanPredictor",
]
