"""The one certificate every applied plan passes: the exact collision constraint of its mode.

Per neighbour j and step l the paper's constraint (eq. drcvar_final, support R^3, shared dual)
is dist(z_i - z_j, K) >= margin with K = O_j ⊕ S_alpha and margin = d_min + theta / alpha
(`riskmpc.geometry.inflated`); the deterministic baseline is the same with K = O_j and
margin = d_min, and the chance-constrained baseline with K = O_j ⊕ E, E the Gaussian confidence
ellipsoid of the errors, and margin = d_min (`riskmpc.geometry.gaussian`). For any unit n,
n^T (z_i - z_j) - h_K(n) <= dist(z_i - z_j, K), with equality at the normal through the closest
point. So a plan is certified step by step by half-spaces
(cheap, vectorised over neighbours and steps), and where those fall just short, by the exact
projection; a step whose best half-space misses by more than `_EXACT_BAND` is rejected without
it (the projection could only help by second-order terms), which is conservative, never unsafe.

The exact check never raises: it reports n^T r - h_K(n) for the normal through the projection's
closest point (`riskmpc.geometry.inflated.inflated_distance`), a lower bound of the distance for
any normal. A projection that fails, or one past the period's deadline, leaves the half-space
bound in place and is counted (`Certificate.exact_failed`, `.exact_skipped`).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.geometry import box_point_distance
from riskmpc.geometry.gaussian import ellipsoid_root, gaussian_distance, gaussian_moments
from riskmpc.geometry.inflated import BoxFrame, box_normals, inflated_distance
from riskmpc.risk import tail_mean
from riskmpc.types import FloatArray, Mode

__all__ = ["Certificate", "InflatedForecasts", "certify"]

_EXACT_BAND = 0.05  # [m]


@dataclass(frozen=True)
class InflatedForecasts:
    """The neighbours' inflated shapes K_jl over the horizon, as arrays: O_j ⊕ S_alpha,jl
    (DR-CVaR), O_j (deterministic) or O_j ⊕ E_jl (chance).

    Attributes:
        centers: Predicted positions z_j(k+l|k) [m], (J, T, 3).
        rotations: Each box's body-to-world rotation, (J, 3, 3).
        half: Each box's half side lengths [m], (J, 3).
        samples: Error samples after the warm-up rule [m], (J, T, N_s, 3).
        weights: Their weights pi_n, (J, T, N_s); rows sum to 1.
        alpha: CVaR level alpha.
        margin: d_min + theta_jl / alpha [m], (J, T) (d_min but for DR-CVaR).
        mode: Which constraint (deterministic: samples unused).
        mean: Chance mode: the errors' weighted mean mu_jl [m], (J, T, 3) (zeros otherwise).
        root: Chance mode: `ellipsoid_root` of their covariance [m], (J, T, 3, 3) (zeros
            otherwise).
    """

    centers: FloatArray
    rotations: FloatArray
    half: FloatArray
    samples: FloatArray
    weights: FloatArray
    alpha: float
    margin: FloatArray
    mode: Mode
    mean: FloatArray
    root: FloatArray

    @classmethod
    def from_forecasts(
        cls,
        forecasts: list[NeighbourForecast],
        theta: float | FloatArray,
        alpha: float,
        d_min: float,
        mode: Mode,
        horizon: int,
    ) -> InflatedForecasts:
        """Stack forecasts, applying the warm-up rule (no samples yet: one zero, theta = 0).

        Raises:
            ValueError: A shape is not a centred box (the form `riskmpc.geometry.box` gives).
        """
        frames = [f.frame for f in forecasts if f.frame is not None]
        if len(frames) < len(forecasts):
            raise ValueError(
                "the halfspace solver path needs box shapes (riskmpc.geometry.box); "
                "use solver.nlp_solver: ipopt for other polytopes"
            )
        J, n_s = len(forecasts), forecasts[0].samples.shape[1] if forecasts else 1
        weights = np.array([f.weights for f in forecasts]).reshape(J, horizon, n_s)
        samples = np.array([f.samples for f in forecasts]).reshape(J, horizon, n_s, 3)
        has = weights.sum(axis=2) > 0
        weights = np.where(has[..., None], weights, 0.0)
        weights[..., 0] = np.where(has, weights[..., 0], 1.0)
        samples = np.where(has[..., None, None], samples, 0.0)
        theta_l = np.where(has, theta, 0.0) if mode is Mode.DRCVAR else np.zeros(has.shape)
        mean, root = np.zeros((J, horizon, 3)), np.zeros((J, horizon, 3, 3))
        if mode is Mode.CHANCE:
            mean, cov = gaussian_moments(samples, weights)
            root = ellipsoid_root(cov, alpha)
        return cls(
            np.array([f.centers for f in forecasts]).reshape(J, horizon, 3),
            np.array([frame.rotation for frame in frames]).reshape(J, 3, 3),
            np.array([frame.half for frame in frames]).reshape(J, 3),
            samples,
            weights,
            float(alpha),
            d_min + theta_l / alpha,
            mode,
            mean,
            root,
        )

    def __len__(self) -> int:
        return int(self.centers.shape[0])

    def support(self, normals: FloatArray) -> FloatArray:
        """h_K(n_jl) for unit normals (..., J, T, 3) -> (..., J, T) [m] (leading axes: several
        sets of normals at once)."""
        # Batched matmuls rather than einsum: several times faster at 16 neighbours and T = 20,
        # where this runs for every candidate and every check (docs/performance.md).
        local = normals @ self.rotations
        h: FloatArray = (np.abs(local) @ self.half[:, :, None])[..., 0]
        if self.mode is Mode.DETERMINISTIC:
            return h
        if self.mode is Mode.CHANCE:
            spread = np.linalg.norm(np.einsum("jtkm,...jtm->...jtk", self.root, normals), axis=-1)
            chance: FloatArray = h + np.einsum("jtk,...jtk->...jt", self.mean, normals) + spread
            return chance
        projections = (self.samples @ normals[..., None])[..., 0]
        return h + tail_mean(projections, self.weights, self.alpha)

    def halfspace_offsets(self, normals: FloatArray) -> FloatArray:
        """c_jl with n_jl^T z_i >= c_jl the certified half-space of each (j, l), (..., J, T) [m]
        for normals (..., J, T, 3)."""
        offsets: FloatArray = (
            np.einsum("...jtk,jtk->...jt", normals, self.centers)
            + self.support(normals)
            + self.margin
        )
        return offsets

    def directions(self, points: FloatArray) -> FloatArray:
        """Unit normals (J, T, 3) for positions z_i(l) (T, 3): those of each O_j moved by the
        weighted mean error, through its closest point (the nearest face's normal inside).

        Exact for K when the samples coincide, a close guess otherwise; any unit normal gives
        a valid (if conservative) half-space.
        """
        relative = points[None] - self.centers - self._shift
        direction = box_normals(relative @ self.rotations, self.half[:, None, :])
        unit: FloatArray = direction @ self.rotations.transpose(0, 2, 1)
        return unit

    @functools.cached_property
    def _shift(self) -> FloatArray:
        """The weighted mean error per (j, l) [m], (J, T, 3) (zeros when deterministic)."""
        if self.mode is Mode.DETERMINISTIC:
            return np.zeros(self.centers.shape)
        shift: FloatArray = (self.weights[..., None, :] @ self.samples)[..., 0, :]
        return shift

    def _direction(self, point: FloatArray, j: int, l: int) -> FloatArray:
        """`directions` for one point, neighbour j and step l, (3,)."""
        R = self.rotations[j]
        shift = 0.0 if self.mode is Mode.DETERMINISTIC else self.weights[j, l] @ self.samples[j, l]
        normal: FloatArray = R @ box_normals((point - self.centers[j, l] - shift) @ R, self.half[j])
        return normal

    def exact_slack(self, point: FloatArray, j: int, l: int) -> tuple[float, bool]:
        """dist(z_i - z_j, K_jl) - margin_jl at one (neighbour, step) [m], and whether the
        projection solved; a lower bound of it when it did not (see the module docstring)."""
        relative = np.asarray(point, float) - self.centers[j, l]
        frame = BoxFrame(self.rotations[j], self.half[j])
        if self.mode is Mode.CHANCE:
            guess = self._direction(np.asarray(point, float), j, l)
            ellipsoid = gaussian_distance(relative, frame, self.mean[j, l], self.root[j, l], guess)
            distance, solved = ellipsoid.lower, ellipsoid.solved
        elif self.mode is Mode.DRCVAR:
            guess = self._direction(np.asarray(point, float), j, l)
            inflated = inflated_distance(
                relative, frame, self.samples[j, l], self.weights[j, l], self.alpha, guess
            )
            distance, solved = inflated.lower, inflated.solved
        else:
            distance = float(
                box_point_distance(relative, 2 * frame.half, np.zeros(3), frame.rotation)
            )
            solved = True
        return distance - float(self.margin[j, l]), solved


@dataclass(frozen=True)
class Certificate:
    """The check of one plan against every neighbour.

    Attributes:
        slack: Per neighbour and step, a lower bound of dist - margin [m], (J, T); exact
            where the half-spaces fell short by less than `_EXACT_BAND`.
        exact_checks: Steps that needed the exact projection.
        tolerance: Slack accepted below zero [m] (solver round-off).
        exact_failed: Exact checks whose projection QP failed (their half-space bound stands).
        exact_skipped: Exact checks not made because the deadline had passed.
    """

    slack: FloatArray
    exact_checks: int
    tolerance: float
    exact_failed: int = 0
    exact_skipped: int = 0

    # Cached: a candidate's checks ask for these several times (the slack is never changed).
    @functools.cached_property
    def certified(self) -> bool:
        return bool((self.slack >= -self.tolerance).all())

    @functools.cached_property
    def min_slack(self) -> float:
        return float(self.slack.min()) if self.slack.size else float("inf")


def certify(
    positions: FloatArray,
    neighbours: InflatedForecasts,
    normals: FloatArray | None = None,
    tolerance: float = 1e-6,
    deadline: float = np.inf,
    normal_offsets: FloatArray | None = None,
) -> Certificate:
    """Certify planned positions z_i(k+l|k), l = 1..T, (T, 3), against every neighbour.

    Args:
        positions: The plan's positions after the current one [m], (T, 3).
        neighbours: The inflated forecasts.
        normals: Half-space normals the plan was built with, (J, T, 3), or None.
        tolerance: Accepted negative slack [m].
        deadline: `time.perf_counter()` value after which no exact check starts.
        normal_offsets: `neighbours.halfspace_offsets(normals)`, when the caller has it (the
            plan's QP did): not computed again.
    """
    positions = np.asarray(positions, float)
    # The normals through the closest points, and the plan's own: both sets in one pass.
    closest = neighbours.directions(positions)[None]
    tries = closest if normals is None else np.concatenate([closest, normals[None]])
    if normals is not None and normal_offsets is not None:
        offsets = np.concatenate([neighbours.halfspace_offsets(closest), normal_offsets[None]])
    else:
        offsets = neighbours.halfspace_offsets(tries)
    slack = np.max(np.einsum("sjtk,tk->sjt", tries, positions) - offsets, axis=0).reshape(
        len(neighbours), len(positions)
    )
    near_miss = (slack < -tolerance) & (slack >= -_EXACT_BAND)
    close = np.argwhere(near_miss) if near_miss.any() else np.zeros((0, 2), int)
    failed = skipped = 0
    for j, l in close:
        if time.perf_counter() >= deadline:
            skipped += 1
            continue
        exact, solved = neighbours.exact_slack(positions[l], int(j), int(l))
        failed += not solved
        slack[j, l] = max(slack[j, l], exact)
    return Certificate(slack, len(close) - skipped, tolerance, failed, skipped)
