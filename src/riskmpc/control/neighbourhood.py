"""Which neighbours a period works on in full, and which a closed-form bound certifies.

K_jl = O_j ⊕ S_alpha lies in the box O_j swept by the ball of radius s_jl = max_n ||w_n||
(the longest error sample), so dist(z_i - c_jl, O_j) - s_jl <= dist(z_i - c_jl, K_jl), with the
box distance in closed form: a plan whose positions keep that bound above the margin meets the
paper's constraint for (j, l) without a half-space, a row or a projection. (A bounding ball of
K_jl, radius ||half_j|| + s_jl, would do too, but for a long shape it is far too large: 50 m
for a 100 m prism.) A neighbour that stays farther by this bound than the robot can fly by
step l (plus the margin) is *far*: it gets no rows, and the certificate checks every applied
plan against its bound. The others are *near*, nearest first; beyond `max_near` of them the
rest are checked by the bound too, so the work per period is bounded while every neighbour is
still covered.
"""

from __future__ import annotations

import numpy as np

from riskmpc.constraints.base import NeighbourForecast
from riskmpc.control.halfspace_problem import FarNeighbours
from riskmpc.geometry.gaussian import ellipsoid_root, gaussian_moments
from riskmpc.geometry.polytope import boxes_distance
from riskmpc.types import FloatArray, Mode

__all__ = ["Neighbourhood", "split_neighbours"]


class Neighbourhood:
    """The result of `split_neighbours`: near indices (nearest first) and the far bounds."""

    def __init__(self, near: list[int], far: FarNeighbours) -> None:
        self.near = near
        self.far = far


def split_neighbours(
    forecasts: list[NeighbourForecast],
    reference: FloatArray,
    origin: FloatArray,
    reach: FloatArray,
    theta: float | FloatArray,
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
    rotation = np.array([frame.rotation for frame in frames])
    half = np.array([frame.half for frame in frames])
    if mode is Mode.DETERMINISTIC:
        spread = np.zeros(has.shape)  # K = O: the samples are not read
    elif mode is Mode.DRCVAR:
        samples = np.array([f.samples for f in forecasts])
        norms = np.where(weights > 0, np.sqrt((samples * samples).sum(axis=-1)), 0.0)
        spread = norms.max(axis=-1, initial=0.0)
    else:
        # Chance: h_E(n) <= |mu| + ||L||_2 for every unit n, so E lies in that ball
        # (no samples yet: weights 0, so mu = 0 and L = 0).
        mean, cov = gaussian_moments(np.array([f.samples for f in forecasts]), weights)
        root = ellipsoid_root(cov, alpha)
        spread = np.linalg.norm(mean, axis=-1) + np.linalg.norm(root, ord=2, axis=(-2, -1))
    theta_l = np.where(has, theta, 0.0) if mode is Mode.DRCVAR else np.zeros(has.shape)
    margin = d_min + theta_l / alpha
    # The bound's slack at the present position and along the reference, (J, T) [m].
    at_origin = boxes_distance(origin - centers, rotation, half) - spread - margin
    along = boxes_distance(reference[None] - centers, rotation, half) - spread - margin
    far = np.all(at_origin - reach > 0, axis=1)  # the bound is 1-Lipschitz in z_i
    proximity = along.min(axis=1)
    candidates = [j for j in np.argsort(proximity, kind="stable") if not far[j]]
    near = [int(j) for j in candidates[:max_near]]
    bounded = sorted(set(range(len(forecasts))) - set(near))
    return Neighbourhood(
        near,
        FarNeighbours(
            centers[bounded],
            rotation[bounded],
            half[bounded],
            spread[bounded],
            margin[bounded],
            np.asarray(bounded, float),
        ),
    )
