"""What one period of the halfspace path is given, and its packing into the audit record.

A `PeriodProblem` holds the near neighbours in full (their forecasts), the far ones as
bounding balls, and every neighbour's side of its reciprocal half-spaces (near or far). `pack`
writes it as one float vector whose header says how many of each it holds, so that `unpack`
needs no knowledge of the run; `riskmpc replay` plans again from exactly these numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.types import FloatArray

__all__ = ["FarNeighbours", "PeriodProblem", "PROBLEM_LAYOUT_VERSION"]

# Bumped whenever the packing below changes; `unpack` refuses any other. Layout 5 is layout 4
# with one theta per step l (the calibrated radius, `riskmpc.calibrated`); a scalar theta is
# still packed as layout 4, so that records of either kind replay.
PROBLEM_LAYOUT_VERSION = 4
_PER_STEP_THETA_LAYOUT = 5
_HEADER = 7  # version, J (near), F (far), P (paired), N_s, m (faces per shape), own plan (0/1)


@dataclass(frozen=True)
class FarNeighbours:
    """Neighbours checked by bounding balls only: dist(z_i - z_j, K_jl) >= ||z_i - c_jl|| - rho_jl.

    Attributes:
        centers: Predicted positions c_jl [m], (F, T, 3).
        radius: rho_jl, the radius of a ball about c_jl holding K_jl = O_j ⊕ S_alpha [m], (F, T).
        margin: The margin d_min + theta_jl / alpha of each (j, l) [m], (F, T).
        index: Each one's position in the list of neighbours the controller was given, (F,).
    """

    centers: FloatArray
    radius: FloatArray
    margin: FloatArray
    index: FloatArray

    @classmethod
    def empty(cls, horizon: int) -> FarNeighbours:
        return cls(
            np.zeros((0, horizon, 3)), np.zeros((0, horizon)), np.zeros((0, horizon)), np.zeros(0)
        )

    def __len__(self) -> int:
        return int(self.centers.shape[0])

    def slack(self, positions: FloatArray) -> FloatArray:
        """||z_i(l) - c_jl|| - rho_jl - margin_jl for positions (T, 3), (F, T) [m]: a lower
        bound of the constraint's slack, so >= 0 certifies (j, l)."""
        gap = np.linalg.norm(positions[None] - self.centers, axis=-1)
        return gap - self.radius - self.margin


@dataclass(frozen=True)
class PeriodProblem:
    """The data of one period (everything `_plan` uses besides the reference it continues).

    Attributes:
        x0: Current state (n_x,).
        goal: Reference state x_ref (n_x,).
        theta, alpha, d_min: The risk parameters [m, -, m]; theta is one number, or one per
            step l = 1..T, (T,).
        neighbours: The near neighbours (static obstacles included), in full.
        own_plan: This robot's side of the reciprocal half-spaces, (T, 3); None: none.
        own_half: Half extents of this robot's box, aligned with the world axes [m], (3,).
        pair_plans: Where both robots of each pair take the neighbour to be [m], (P, T, 3):
            its shared plan, or its present position.
        pair_halves: Each paired neighbour's world-aligned half extents [m], (P, 3).
        pair_index: Each paired neighbour's position in the list the controller was given, (P,).
        far: The other neighbours, as bounding balls.
        near_index: Each near neighbour's position in the list the controller was given, (J,).
    """

    x0: FloatArray
    goal: FloatArray
    theta: float | FloatArray
    alpha: float
    d_min: float
    neighbours: tuple[NeighbourForecast, ...]
    own_plan: FloatArray | None
    own_half: FloatArray
    pair_plans: FloatArray
    pair_halves: FloatArray
    pair_index: FloatArray
    far: FarNeighbours
    near_index: FloatArray

    def pack(self) -> FloatArray:
        """One float vector: a header, then every array in a fixed order."""
        J, F, P = len(self.neighbours), len(self.far), len(self.pair_index)
        n_s = self.neighbours[0].samples.shape[1] if J else 0
        m = self.neighbours[0].A.shape[0] if J else 0
        per_step = np.ndim(self.theta) > 0
        layout = _PER_STEP_THETA_LAYOUT if per_step else PROBLEM_LAYOUT_VERSION
        parts = [
            [layout, J, F, P, n_s, m, float(self.own_plan is not None)],
            self.x0,
            self.goal,
            np.atleast_1d(self.theta),
            [self.alpha, self.d_min],
            self.own_half,
        ]
        if self.own_plan is not None:
            parts.append(self.own_plan.ravel())
        for f in self.neighbours:
            parts += [f.centers.ravel(), f.A.ravel(), f.b, f.samples.ravel(), f.weights.ravel()]
        parts += [self.pair_plans.ravel(), self.pair_halves.ravel(), self.pair_index]
        parts.append(self.near_index)
        far = self.far
        parts += [far.centers.ravel(), far.radius.ravel(), far.margin.ravel(), far.index]
        return np.concatenate([np.asarray(p, float).ravel() for p in parts])

    @classmethod
    def unpack(cls, data: FloatArray, n_x: int, horizon: int) -> PeriodProblem:
        """The problem `pack` wrote.

        Raises:
            ValueError: The vector was packed by another layout version, or is cut short.
        """
        data = np.asarray(data, float)
        layouts = (PROBLEM_LAYOUT_VERSION, _PER_STEP_THETA_LAYOUT)
        if data.size < _HEADER or int(data[0]) not in layouts:
            found = int(data[0]) if data.size else None
            raise ValueError(
                f"the period's data has layout {found}; this riskmpc reads layouts "
                f"{layouts} only (the record was written by another version: "
                "run the scenario again to record it anew)"
            )
        J, F, P, n_s, m, has_own = (int(v) for v in data[1:_HEADER])
        T = horizon
        reader = _Reader(data, _HEADER)
        x0, goal = reader.take(n_x), reader.take(n_x)
        per_step = int(data[0]) == _PER_STEP_THETA_LAYOUT
        theta = reader.take(T).copy() if per_step else float(reader.take(1)[0])
        alpha, d_min = (float(v) for v in reader.take(2))
        own_half = reader.take(3)
        own_plan = reader.take(T * 3).reshape(T, 3) if has_own else None
        neighbours = tuple(
            NeighbourForecast(
                reader.take(T * 3).reshape(T, 3),
                reader.take(m * 3).reshape(m, 3),
                reader.take(m),
                reader.take(T * n_s * 3).reshape(T, n_s, 3),
                reader.take(T * n_s).reshape(T, n_s),
            )
            for _ in range(J)
        )
        pair_plans = reader.take(P * T * 3).reshape(P, T, 3)
        pair_halves = reader.take(P * 3).reshape(P, 3)
        pair_index = reader.take(P)
        near_index = reader.take(J)
        far = FarNeighbours(
            reader.take(F * T * 3).reshape(F, T, 3),
            reader.take(F * T).reshape(F, T),
            reader.take(F * T).reshape(F, T),
            reader.take(F),
        )
        reader.done()
        return cls(
            x0,
            goal,
            theta,
            alpha,
            d_min,
            neighbours,
            own_plan,
            own_half,
            pair_plans,
            pair_halves,
            pair_index,
            far,
            near_index,
        )


class _Reader:
    """Consecutive slices of a packed vector, with a check that nothing is left over."""

    def __init__(self, data: FloatArray, at: int) -> None:
        self.data, self.at = data, at

    def take(self, size: int) -> FloatArray:
        if self.at + size > self.data.size:
            raise ValueError(f"the period's data is cut short ({self.data.size} numbers)")
        out = self.data[self.at : self.at + size]
        self.at += size
        return out

    def done(self) -> None:
        if self.at != self.data.size:
            raise ValueError(
                f"the period's data has {self.data.size - self.at} more numbers than its header "
                "says"
            )
