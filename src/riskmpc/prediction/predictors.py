"""Predictions z_j(k+l|k) of a neighbour's future positions (paper Sec. II-A).

Agent i needs, at control step k, the positions z_j(k+l|k), l = 0..T, of each neighbour j.
In the distributed setting j broadcasts its own last MPC plan; in the decentralized setting i
extrapolates what it observes at constant velocity. Both are `Predictor`s.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass, field
from typing import Protocol, SupportsIndex, cast

import numpy as np

from riskmpc.types import FloatArray

__all__ = [
    "ConstantVelocityPredictor",
    "NeighbourTrack",
    "Predictor",
    "SharedPlan",
    "SharedPlanPredictor",
]


def _as_step(value: object, name: str) -> int:
    """Return `value` as a non-negative int control step, or raise ValueError naming it."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a non-negative integer control step, got {value!r}")
    try:
        # accepts int and NumPy integers, rejects floats (operator.index does the checking)
        step = operator.index(cast(SupportsIndex, value))
    except TypeError:
        raise ValueError(
            f"{name} must be a non-negative integer control step, got {value!r}"
        ) from None
    if step < 0:
        raise ValueError(f"{name} must be a non-negative integer control step, got {step}")
    return step


def _as_frozen_array(value: object, shape: tuple[int | None, ...], name: str) -> FloatArray:
    """Copy `value` into a finite, read-only float64 array of `shape` (None = any length >= 1)."""
    array = np.array(value, dtype=np.float64)
    ok = array.ndim == len(shape) and all(
        (n >= 1 if s is None else n == s) for n, s in zip(array.shape, shape, strict=True)
    )
    if not ok:
        wanted = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {wanted} with n >= 1, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must contain only finite values")
    array.setflags(write=False)
    return array


def _check_horizon_dt(horizon: int, dt: float) -> None:
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
        raise ValueError(f"horizon must be an integer >= 1 (steps), got {horizon!r}")
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be a finite sampling time > 0 (seconds), got {dt!r}")


@dataclass(frozen=True, eq=False)
class SharedPlan:
    """A neighbour's MPC plan as received over the network (distributed setting).

    Attributes:
        step: Control step k0 at which the neighbour computed the plan.
        positions: Planned positions at steps k0, k0+1, ..., k0+T_j, shape (T_j+1, 3), metres.
    """

    step: int
    positions: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "step", _as_step(self.step, "step"))
        object.__setattr__(
            self, "positions", _as_frozen_array(self.positions, (None, 3), "positions")
        )


@dataclass(frozen=True, eq=False)
class NeighbourTrack:
    """What agent i knows about neighbour j at the current control step.

    Attributes:
        step: The current control step k.
        position: Observed position z_j(k|k), shape (3,), metres (possibly noisy).
        velocity: Observed velocity, shape (3,), m/s (possibly noisy).
        plan: The neighbour's last plan received, or None when nothing has arrived yet.
    """

    step: int
    position: FloatArray
    velocity: FloatArray
    plan: SharedPlan | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "step", _as_step(self.step, "step"))
        object.__setattr__(self, "position", _as_frozen_array(self.position, (3,), "position"))
        object.__setattr__(self, "velocity", _as_frozen_array(self.velocity, (3,), "velocity"))
        if self.plan is not None and not isinstance(self.plan, SharedPlan):
            raise ValueError(f"plan must be a SharedPlan or None, got {type(self.plan).__name__}")


class Predictor(Protocol):
    """Predicts a neighbour's positions over the MPC horizon.

    Contract: `predict(track, horizon, dt)` returns a new float64 array of shape
    (horizon+1, 3) in metres whose row l is z_j(k+l|k) for l = 0..horizon, where
    k = `track.step` (so row 0 is the prediction for the current step). `horizon` is the
    number of steps T >= 1 and `dt` the sampling time in seconds (> 0). It raises ValueError
    on bad arguments and never returns non-finite numbers.
    """

    def predict(self, track: NeighbourTrack, horizon: int, dt: float) -> FloatArray:
        """Return z_j(k+l|k) for l = 0..horizon, shape (horizon+1, 3) (contract above)."""
        ...


@dataclass(frozen=True)
class ConstantVelocityPredictor:
    """Decentralized prediction: z_j(k+l|k) = z_j(k) + l * dt * v_j(k) (paper Sec. II-A)."""

    def predict(self, track: NeighbourTrack, horizon: int, dt: float) -> FloatArray:
        """Extrapolate the observed state at constant velocity.

        Args:
            track: Observed position (m) and velocity (m/s) of the neighbour at step k.
            horizon: Number of steps T >= 1.
            dt: Sampling time in seconds, > 0.

        Returns:
            Positions for l = 0..T, shape (T+1, 3), metres.
        """
        _check_horizon_dt(horizon, dt)
        lookahead_s = dt * np.arange(horizon + 1, dtype=np.float64)
        return track.position[np.newaxis, :] + lookahead_s[:, np.newaxis] * track.velocity


@dataclass(frozen=True)
class SharedPlanPredictor:
    """Distributed prediction: the neighbour's last shared plan, shifted to the current step.

    A plan computed at step k0 predicts step k0+m in row m, so at step k the prediction for
    k+l is row (k - k0) + l. Rows past the end of the plan repeat its last position: a
    neighbour's plan ends at rest near its goal (the MPC terminal state), so holding it
    there is the plan's own statement about where it stays, unlike extrapolating a velocity.

    Attributes:
        fallback: Predictor used while no plan has been received (e.g. at step 0).
    """

    fallback: Predictor = field(default_factory=ConstantVelocityPredictor)

    def predict(self, track: NeighbourTrack, horizon: int, dt: float) -> FloatArray:
        """Shift the neighbour's shared plan by the steps elapsed since it was computed.

        Args:
            track: Neighbour state at step k and its last received plan (or None).
            horizon: Number of steps T >= 1.
            dt: Sampling time in seconds, > 0 (used only by the fallback).

        Returns:
            Positions for l = 0..T, shape (T+1, 3), metres.

        Raises:
            ValueError: If the plan is from the future (track.step < plan.step).
        """
        _check_horizon_dt(horizon, dt)
        plan = track.plan
        if plan is None:
            return self.fallback.predict(track, horizon, dt)
        elapsed = track.step - plan.step
        if elapsed < 0:
            raise ValueError(
                f"track.plan.step ({plan.step}) must not exceed track.step ({track.step}): "
                "a plan cannot come from a future step"
            )
        rows = np.minimum(elapsed + np.arange(horizon + 1), plan.positions.shape[0] - 1)
        return plan.positions[rows].copy()
