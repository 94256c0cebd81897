"""What one period of the halfspace path is given, and its packing into the audit record.

A `HalfspaceProblem` is the period's `riskmpc.control.protocol.PeriodProblem` as the halfspace
path sorts it: it holds the near neighbours in full (their forecasts), the far ones as boxes
swept by a ball (a closed-form bound), and every neighbour's side of its reciprocal half-spaces
(near or far). `pack` writes it as one float vector whose header says how many of each it
holds, so that `unpack` needs no knowledge of the run; `riskmpc replay` plans again from
exactly these numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.geometry.polytope import boxes_distance
from riskmpc.types import FloatArray

__all__ = ["FarNeighbours", "HalfspaceProblem", "PROBLEM_LAYOUT_VERSION"]

# Bumped whenever the packing below changes; `unpack` reads the layouts listed here. The
# per-step layout has one theta per step l (the calibrated radius, `riskmpc.calibrated`); a
# scalar theta is packed as the other, so that records of either kind replay. Layouts 6 and 7
# hold the far neighbours' boxes; 4 and 5 held bounding balls, read as boxes of no extent.
PROBLEM_LAYOUT_VERSION = 6
_PER_STEP_THETA_LAYOUT = 7
_BALL_LAYOUTS = {4: False, 5: True}  # layout -> per-step theta
_LAYOUTS = {**_BALL_LAYOUTS, PROBLEM_LAYOUT_VERSION: False, _PER_STEP_THETA_LAYOUT: True}
_HEADER = 7  # version, J (near), F (far), P (paired), N_s, m (faces per shape), own plan (0/1)


@dataclass(frozen=True)
class FarNeighbours:
    """Neighbours checked by a closed-form bound only.

    K_jl = O_j ⊕ S_jl with every error in S_jl no longer than s_jl, so K_jl lies in O_j swept
    by the ball of radius s_jl and, the box distance being 1-Lipschitz,
    dist(z_i - c_jl, K_jl) >= dist(z_i - c_jl, O_j) - s_jl, with the exact box distance.
    A box with zero half extents is a ball of radius s_jl: that is how records of layouts 4
    and 5, which held bounding balls, are read.

    Attributes:
        centers: Predicted positions c_jl [m], (F, T, 3).
        rotation: Each box's body-to-world rotation, (F, 3, 3).
        half: Each box's half extents [m], (F, 3).
        spread: s_jl, the longest error of S_jl (a bound of E's for the chance mode) [m], (F, T).
        margin: The margin d_min + theta_jl / alpha of each (j, l) [m], (F, T).
        index: Each one's position in the list of neighbours the controller was given, (F,).
    """

    centers: FloatArray
    rotation: FloatArray
    half: FloatArray
    spread: FloatArray
    margin: FloatArray
    index: FloatArray

    @classmethod
    def empty(cls, horizon: int) -> FarNeighbours:
        return cls(
            np.zeros((0, horizon, 3)),
            np.zeros((0, 3, 3)),
            np.zeros((0, 3)),
            np.zeros((0, horizon)),
            np.zeros((0, horizon)),
            np.zeros(0),
        )

    def __len__(self) -> int:
        return int(self.centers.shape[0])

    def slack(self, positions: FloatArray) -> FloatArray:
        """dist(z_i(l) - c_jl, O_j) - s_jl - margin_jl for positions (T, 3), (F, T) [m]: a lower
        bound of the constraint's slack, so >= 0 certifies (j, l)."""
        gap = boxes_distance(positions[None] - self.centers, self.rotation, self.half)
        return gap - self.spread - self.margin


@dataclass(frozen=True)
class HalfspaceProblem:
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
        far: The other neighbours, as boxes swept by a ball.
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
        parts += [far.centers.ravel(), far.rotation.ravel(), far.half.ravel(), far.spread.ravel()]
        parts += [far.margin.ravel(), far.index]
        return np.concatenate([np.asarray(p, float).ravel() for p in parts])

    @classmethod
    def unpack(cls, data: FloatArray, n_x: int, horizon: int) -> HalfspaceProblem:
        """The problem `pack` wrote.

        Raises:
            ValueError: The vector was packed by another layout version, or is cut short.
        """
        data = np.asarray(data, float)
        layouts = tuple(sorted(_LAYOUTS))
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
        layout = int(data[0])
        per_step = _LAYOUTS[layout]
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
        centers = reader.take(F * T * 3).reshape(F, T, 3)
        if layout in _BALL_LAYOUTS:  # balls: boxes of no extent, swept by the ball's radius
            rotation, half = np.tile(np.eye(3), (F, 1, 1)), np.zeros((F, 3))
        else:
            rotation, half = reader.take(F * 9).reshape(F, 3, 3), reader.take(F * 3).reshape(F, 3)
        spread = reader.take(F * T).reshape(F, T)
        far = FarNeighbours(
            centers, rotation, half, spread, reader.take(F * T).reshape(F, T), reader.take(F)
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
