"""Perturbations added to what an agent perceives of its neighbours (paper Sec. III-C, baselines).

The baseline comparison adds Gaussian noise to the perceived states and predictions of the
other agents at each step. The calibration experiment also draws heavy-tailed (Student-t with 3
degrees of freedom) and Laplace noise, scaled to the same standard deviation, adds a constant
bias, and steps the standard deviation up during a run (a shift the learned errors lag).
`NoNoise` is the null object used when no noise is wanted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from riskmpc.types import FloatArray

__all__ = ["DISTRIBUTIONS", "RandomNoise", "NoNoise", "Noise"]

# The shapes a noise can take, each scaled to unit variance by `_unit_draw`.
DISTRIBUTIONS = ("gaussian", "student_t", "laplace")
_T_DOF = 3.0  # Student-t degrees of freedom: the heaviest tail with a finite variance (3)


class Noise(Protocol):
    """Perturbs an array of perceived quantities.

    Contract: `perturb(array, step)` returns a NEW float64 array of the same shape and leaves
    its argument untouched; any randomness comes from a generator the object was given. `step`
    is the control step k the perceived quantities belong to (a noise may change with it).
    """

    def perturb(self, array: FloatArray, step: int = 0) -> FloatArray:
        """Return a perturbed copy of `array` (contract above)."""
        ...


@dataclass(frozen=True)
class NoNoise:
    """Null object: returns an unchanged copy."""

    def perturb(self, array: FloatArray, step: int = 0) -> FloatArray:
        """Return a float64 copy of `array`."""
        return np.array(array, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class RandomNoise:
    """Adds i.i.d. noise of standard deviation sigma to every entry, plus a constant bias.

    Attributes:
        sigma: Standard deviation, >= 0, in the units of the perturbed array (m, m/s).
        rng: The only source of randomness; seed it to reproduce a run.
        distribution: One of `DISTRIBUTIONS`: Gaussian N(0, sigma^2) (the paper's), Student-t
            with 3 degrees of freedom scaled by sigma / sqrt(3), or Laplace with scale
            sigma / sqrt(2); all three have standard deviation sigma.
        bias: Added to every row of the last axis (a biased predictor) [units of the array],
            shape (3,) or broadcastable; None: none.
        shift_step: From this control step on, the standard deviation is sigma * shift_factor
            (a shift of the error distribution during a run); None: never.
        shift_factor: The factor of that shift, > 0.
    """

    sigma: float
    rng: np.random.Generator
    distribution: str = "gaussian"
    bias: FloatArray | None = None
    shift_step: int | None = None
    shift_factor: float = 1.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.sigma) or self.sigma < 0.0:
            raise ValueError(f"sigma must be a finite standard deviation >= 0, got {self.sigma!r}")
        if not isinstance(self.rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(self.rng).__name__}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}"
            )
        if not (np.isfinite(self.shift_factor) and self.shift_factor > 0.0):
            raise ValueError(f"shift_factor must be a finite number > 0, got {self.shift_factor!r}")

    def perturb(self, array: FloatArray, step: int = 0) -> FloatArray:
        """Return `array` plus a fresh draw of the same shape (and the bias)."""
        values = np.array(array, dtype=np.float64)
        shifted = self.shift_step is not None and step >= self.shift_step
        sigma = self.sigma * (self.shift_factor if shifted else 1.0)
        values += sigma * _unit_draw(self.rng, self.distribution, values.shape)
        if self.bias is not None:
            values += np.asarray(self.bias, float)
        return values


def _unit_draw(rng: np.random.Generator, distribution: str, shape: tuple[int, ...]) -> FloatArray:
    """Zero-mean draws of unit variance."""
    if distribution == "student_t":
        return rng.standard_t(_T_DOF, size=shape) / np.sqrt(_T_DOF / (_T_DOF - 2.0))
    if distribution == "laplace":
        return rng.laplace(0.0, 1.0 / np.sqrt(2.0), size=shape)
    return rng.normal(0.0, 1.0, size=shape)
