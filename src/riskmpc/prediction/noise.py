"""Perturbations added to what an agent perceives of its neighbours (paper Sec. III-C, baselines).

The baseline comparison adds Gaussian noise to the perceived states and predictions of the
other agents at each step. `NoNoise` is the null object used when no noise is wanted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from riskmpc.types import FloatArray

__all__ = ["GaussianNoise", "NoNoise", "Noise"]


class Noise(Protocol):
    """Perturbs an array of perceived quantities.

    Contract: `perturb(array)` returns a NEW float64 array of the same shape and leaves its
    argument untouched; any randomness comes from a generator the object was given.
    """

    def perturb(self, array: FloatArray) -> FloatArray:
        """Return a perturbed copy of `array` (contract above)."""
        ...


@dataclass(frozen=True)
class NoNoise:
    """Null object: returns an unchanged copy."""

    def perturb(self, array: FloatArray) -> FloatArray:
        """Return a float64 copy of `array`."""
        return np.array(array, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class GaussianNoise:
    """Adds i.i.d. N(0, sigma^2) noise to every entry.

    Attributes:
        sigma: Standard deviation, >= 0, in the units of the perturbed array (m, m/s).
        rng: The only source of randomness; seed it to reproduce a run.
    """

    sigma: float
    rng: np.random.Generator

    def __post_init__(self) -> None:
        if not np.isfinite(self.sigma) or self.sigma < 0.0:
            raise ValueError(f"sigma must be a finite standard deviation >= 0, got {self.sigma!r}")
        if not isinstance(self.rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(self.rng).__name__}")

    def perturb(self, array: FloatArray) -> FloatArray:
        """Return `array` plus a fresh Gaussian draw of the same shape."""
        values = np.array(array, dtype=np.float64)
        return values + self.rng.normal(0.0, self.sigma, size=values.shape)
