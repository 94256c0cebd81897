"""Which neighbours a period works on in full, and which a bounding ball certifies.

K_jl = O_j ⊕ S_alpha lies in the ball of radius rho_jl = ||half_j|| + max_n ||w_n|| about the
predicted centre c_jl, so ||z_i - c_jl|| - rho_jl >= dist(z_i - c_jl, K_jl): a plan whose
positions keep that bound above the margin meets the paper's constraint for (j, l) without a
half-space, a row or a projection. A neighbour whose ball stays farther than the robot can fly
by step l (plus the margin) is *far*: it gets no rows, and the certificate checks every applied
plan against its ball. The others are *near*, nearest first; beyond `max_near` of them the rest
are checked by their balls too, so the work per period is bounded while every neighbour is
still covered.
"""

from __future__ import annotations

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.control.problem import FarNeighbours
from riskmpc.geometry.gaussian import ellipsoid_root, gaussian_moments
from riskmpc.types import FloatArray, Mode

__all__ = ["Neighbourhood", "split_neighbours"]


class Neighbourhood:
    """The result of `split_neighbours`: near indices (nearest first) and the far balls."""

    def __init__(self, near: list[int], far: FarNeighbours) -> None:
        self.near = near
        self.far = far


def split_neighbours(
    forecasts: list[NeighbourForecast],
    reference: FloatArray,
    origin: FloatArray,
    reach: FloatArray,
    theta: float,
    alpha: float,
    d_min: float,
    mode: Mode,
    max_near: int,
) -> Neighbourhood:
    """Sort the neighbours into near and far (see the module docstring).

    Args:
        forecasts: Every neighbour (static obstacles included).
        reference: The reference plan's positions z_ref(l), l = 1..T [m], (T, 3).
        origin: The robot's present position [m], (3,).
        reach: How far the robot can be from `origin` at step l [m], (T,).
        theta, alpha, d_min: The risk parameters [m, -, m].
        mode: The collision constraint (its K: O ⊕ S_alpha, O, or O ⊕ E for chance).
        max_near: Most neighbours worked on in full.

    Raises:
        ValueError: A shape is not a centred box.
    """
    T = reference.shape[0]
    if not forecasts:
        return Neighbourhood([], FarNeighbours.empty(T))
    frames = [f.frame for f in forecasts if f.frame is not None]
    if len(frames) < len(forecasts):
        raise ValueError(
            "the halfspace solver path needs box shapes (riskmpc.geometry.box); "
            "use solver.nlp_solver: ipopt for other polytopes"
        )
    centers = np.array([f.centers for f in forecasts]).reshape(len(forecasts), T, 3)
    weights = np.array([f.weights for f in forecasts])
    has = weights.sum(axis=2) > 0  # (J, T): samples exist (else the warm-up rule)
    shape_radius = np.array([np.linalg.norm(frame.half) for frame in frames])
    if mode is Mode.DETERMINISTIC:
        spread = np.zeros(has.shape)  # K = O: the samples are not read
    elif mode is Mode.DRCVAR:
        samples = np.array([f.samples for f in forecasts])
        norms = np.where(weights > 0, np.linalg.norm(samples, axis=-1), 0.0)
        spread = norms.max(axis=-1, initial=0.0)
    else:
        # Chance: h_E(n) <= |mu| + ||L||_2 for every unit n, the ellipsoid's bounding ball
        # (no samples yet: weights 0, so mu = 0 and L = 0).
        mean, cov = gaussian_moments(np.array([f.samples for f in forecasts]), weights)
        root = ellipsoid_root(cov, alpha)
        spread = np.linalg.norm(mean, axis=-1) + np.linalg.norm(root, ord=2, axis=(-2, -1))
    radius = shape_radius[:, None] + spread
    theta_l = np.where(has, theta, 0.0) if mode is Mode.DRCVAR else np.zeros(has.shape)
    margin = d_min + theta_l / alpha
    clear_of_reach = np.linalg.norm(origin - centers, axis=-1) - reach - radius - margin
    far = np.all(clear_of_reach > 0, axis=1)
    proximity = (np.linalg.norm(reference[None] - centers, axis=-1) - radius - margin).min(axis=1)
    candidates = [j for j in np.argsort(proximity, kind="stable") if not far[j]]
    near = [int(j) for j in candidates[:max_near]]
    balls = sorted(set(range(len(forecasts))) - set(near))
    return Neighbourhood(
        near,
        FarNeighbours(centers[balls], radius[balls], margin[balls], np.asarray(balls, float)),
    )
