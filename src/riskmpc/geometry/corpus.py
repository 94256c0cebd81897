"""A corpus of projections onto K = O ⊕ S_alpha, and a bench of the ways to compute dist(r, K).

The exact check (`riskmpc.geometry.inflated.inflated_distance`) must return a sound lower bound
of dist(r, K) for any data a swarm produces. The corpus holds such data: the cases the
controller asked for in recorded runs (`recording`), topped up with generated cases that
stress the geometry (`stress_cases`): coincident, collinear and coplanar samples, spreads
from 1e-9 m to 10 m, alpha * N_s below and above 1, unequal weights, points deep inside K
and far outside it.

Each case is one query: r (3,), the box (rotation (3, 3), half extents (3,)), the samples
w_n (N_s, 3) with weights pi_n (N_s,), alpha, and a guess normal (3,). Cases are stored in an
.npz with the samples padded to the largest N_s (zero weight on the padding).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sp

from riskmpc.geometry import inflated
from riskmpc.geometry.inflated import (
    BoxFrame,
    box_normals,
    capped_hull_support,
    inflated_distance,
)
from riskmpc.types import FloatArray

__all__ = [
    "METHODS",
    "ProjectionCase",
    "evaluate",
    "load_corpus",
    "recording",
    "save_corpus",
    "stress_cases",
]


@dataclass(frozen=True)
class ProjectionCase:
    """One query dist(r, O ⊕ S_alpha); see the module docstring for the shapes [m]."""

    point: FloatArray
    rotation: FloatArray
    half: FloatArray
    samples: FloatArray
    weights: FloatArray
    alpha: float
    guess: FloatArray

    @property
    def frame(self) -> BoxFrame:
        return BoxFrame(self.rotation, self.half)


@contextlib.contextmanager
def recording() -> Iterator[list[ProjectionCase]]:
    """Collect every call of `inflated_distance` made inside the block into the list yielded."""
    cases: list[ProjectionCase] = []

    def record(
        point: FloatArray,
        frame: BoxFrame,
        samples: FloatArray,
        weights: FloatArray,
        alpha: float,
        guess: FloatArray,
    ) -> None:
        cases.append(
            ProjectionCase(
                np.array(point, float),
                np.array(frame.rotation, float),
                np.array(frame.half, float),
                np.array(samples, float).reshape(-1, 3),
                np.array(weights, float).reshape(-1),
                float(alpha),
                np.array(guess, float),
            )
        )

    previous, inflated.RECORDER = inflated.RECORDER, record
    try:
        yield cases
    finally:
        inflated.RECORDER = previous


def _rotation(yaw: float) -> FloatArray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _samples(rng: np.random.Generator, kind: str, n: int, spread: float) -> FloatArray:
    centre = rng.normal(0.0, spread, 3)
    if kind == "coincident":
        return np.tile(centre, (n, 1))
    if kind == "collinear":
        return centre + np.outer(rng.normal(0.0, spread, n), rng.normal(size=3))
    if kind == "coplanar":
        basis = rng.normal(size=(2, 3))
        return centre + rng.normal(0.0, spread, (n, 2)) @ basis
    return centre + rng.normal(0.0, spread, (n, 3))


_KINDS = ("general", "coincident", "collinear", "coplanar")
_PLACES = ("deep inside", "near the surface", "outside", "far")


def stress_cases(count: int, seed: int = 0) -> list[ProjectionCase]:
    """`count` generated cases cycling through every sample kind, spread, alpha, weighting and
    place of the point (see the module docstring)."""
    rng = np.random.default_rng(seed)
    spreads = np.logspace(-9, 1, 11)
    alphas = (0.01, 0.05, 0.1, 0.2, 0.5, 1.0)
    counts = (1, 2, 3, 5, 10, 20, 30)
    cases = []
    for k in range(count):
        kind, place = _KINDS[k % 4], _PLACES[(k // 4) % 4]
        n = counts[(k // 16) % len(counts)]
        spread = float(spreads[rng.integers(len(spreads))])
        alpha = alphas[rng.integers(len(alphas))]
        weights = rng.dirichlet(np.ones(n)) if k % 2 else np.full(n, 1.0 / n)
        half = rng.uniform(0.05, 2.0, 3)
        rotation = _rotation(rng.uniform(-np.pi, np.pi))
        samples = _samples(rng, kind, n, spread)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        centre = weights @ samples
        reach = float(np.abs(direction @ rotation) @ half)
        scale = {
            "deep inside": rng.uniform(0.0, 0.5),
            "near the surface": rng.uniform(0.9, 1.1),
            "outside": rng.uniform(1.1, 3.0),
            "far": rng.uniform(10.0, 100.0),
        }[place]
        point = centre + direction * reach * scale
        guess = rotation @ box_normals((point - centre) @ rotation, half)
        cases.append(ProjectionCase(point, rotation, half, samples, weights, alpha, guess))
    return cases


def save_corpus(path: str | Path, cases: list[ProjectionCase]) -> None:
    """Write cases to an .npz, samples padded with zero-weight rows to the largest N_s."""
    if not cases:
        raise ValueError("cases: the corpus is empty")
    width = max(c.samples.shape[0] for c in cases)
    samples = np.zeros((len(cases), width, 3))
    weights = np.zeros((len(cases), width))
    for k, c in enumerate(cases):
        samples[k, : c.samples.shape[0]] = c.samples
        weights[k, : c.weights.size] = c.weights
    np.savez_compressed(
        path,
        point=np.array([c.point for c in cases]),
        rotation=np.array([c.rotation for c in cases]),
        half=np.array([c.half for c in cases]),
        samples=samples,
        weights=weights,
        count=np.array([c.samples.shape[0] for c in cases]),
        alpha=np.array([c.alpha for c in cases]),
        guess=np.array([c.guess for c in cases]),
    )


def load_corpus(path: str | Path) -> list[ProjectionCase]:
    """The cases of an .npz written by `save_corpus`."""
    with np.load(path) as data:
        d = {k: data[k] for k in data.files}
    return [
        ProjectionCase(
            d["point"][k],
            d["rotation"][k],
            d["half"][k],
            d["samples"][k, : d["count"][k]],
            d["weights"][k, : d["count"][k]],
            float(d["alpha"][k]),
            d["guess"][k],
        )
        for k in range(len(d["alpha"]))
    ]


def _scale(case: ProjectionCase) -> float:
    """The size of a case's data [m]: its largest coordinate of r, the samples and the box."""
    return float(max(np.abs(case.point).max(), np.abs(case.samples).max(), case.half.max()))


def _bound(case: ProjectionCase, normal: FloatArray) -> float:
    """n^T r - h_O(n) - CVaR_alpha(n^T w): a lower bound of dist(r, K) for any unit n."""
    return float(
        normal @ case.point
        - case.frame.support(normal)
        - capped_hull_support(case.samples @ normal, case.weights, case.alpha)
    )


def _clarabel(case: ProjectionCase) -> tuple[float, bool, float]:
    """The projection QP solved by Clarabel (interior point), independent of DAQP.

    Returns:
        The lower bound at the normal through its closest point (or the guess's bound inside
        K or on failure), whether it solved, and ||r - c|| for the closest point c it returns
        clipped into K's parametrisation: an upper bound of dist(r, K) (inf on failure).
    """
    W, n = case.samples, case.samples.shape[0]
    M = np.hstack([case.rotation, W.T])
    P = sp.csc_matrix(np.triu(M.T @ M))
    q = -M.T @ case.point
    eye = np.eye(3 + n)
    A = np.vstack([np.r_[np.zeros(3), np.ones(n)][None], eye, -eye])
    b = np.concatenate([[1.0], case.half, case.weights / case.alpha, case.half, np.zeros(n)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(2 * (3 + n))]
    solution = clarabel.DefaultSolver(P, q, sp.csc_matrix(A), b, cones, settings).solve()
    guess = _bound(case, case.guess)
    if str(solution.status) not in ("Solved", "AlmostSolved"):
        return guess, False, np.inf
    x = np.array(solution.x)
    o = np.clip(x[:3], -case.half, case.half)
    p = np.clip(x[3:], 0.0, case.weights / case.alpha)
    # Only a point of K gives an upper bound: keep p on the simplex (a hair of round-off).
    p = p / p.sum() if p.sum() > 0 else np.full(n, 1.0 / n)
    gap = case.point - case.rotation @ o - W.T @ p
    upper = float(np.linalg.norm(gap))
    if upper <= 1e-10:
        return guess, True, upper
    return max(_bound(case, gap / upper), guess), True, upper


def _daqp(case: ProjectionCase) -> tuple[float, bool, float]:
    found = inflated_distance(
        case.point, case.frame, case.samples, case.weights, case.alpha, case.guess
    )
    return found.lower, found.solved, np.inf


def _guess_only(case: ProjectionCase) -> tuple[float, bool, float]:
    return _bound(case, case.guess), True, np.inf


# Name -> (case -> (lower bound [m], solved, upper bound [m] or inf)).
METHODS = {"daqp": _daqp, "clarabel": _clarabel, "halfspace-bound": _guess_only}


def evaluate(cases: list[ProjectionCase], methods: list[str]) -> dict[str, Any]:
    """Run every method on every case: failures, time per call, soundness and tightness.

    Clarabel always runs first: its closest point, a point of K, gives an upper bound U of
    dist(r, K) independent of DAQP. Every method returns a lower bound L. With tol = 1e-6 m x
    (1 + the data's scale in m), a case where L > U + tol (outside K), or L > tol where
    U <= tol (r in K), is a wrong distance and counts as `unsound`. Outside K, U - L is how
    far the method falls short of the distance.

    Returns:
        {"cases", "outside" (cases with U > tol), "methods": {name: {"failures", "unsound",
        "p50_us", "p99_us", "max_us", "mean_us", "shortfall_p99_m", "shortfall_max_m"}}}.
    """
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"methods: unknown {unknown}; choose from {sorted(METHODS)}")
    order = ["clarabel", *(m for m in methods if m != "clarabel")]
    lower = {name: np.zeros(len(cases)) for name in order}
    upper = np.full(len(cases), np.inf)
    stats: dict[str, dict[str, Any]] = {}
    for name in order:
        method, times, failures = METHODS[name], np.zeros(len(cases)), 0
        for k, case in enumerate(cases):
            start = time.perf_counter()
            value, solved, above = method(case)
            times[k] = time.perf_counter() - start
            lower[name][k], failures = value, failures + (not solved)
            upper[k] = min(upper[k], above)
        stats[name] = {
            "failures": int(failures),
            "p50_us": 1e6 * float(np.median(times)),
            "p99_us": 1e6 * float(np.percentile(times, 99)),
            "max_us": 1e6 * float(times.max()),
            "mean_us": 1e6 * float(times.mean()),
        }
    # The solvers' accuracy is relative: a point of K comes back a few 1e-8 of the data's
    # scale away from r (4e-6 m for samples 40 m out); closer than this, r is in K.
    tol = 1e-6 * (1.0 + np.array([_scale(c) for c in cases]))
    outside = np.isfinite(upper) & (upper > tol)
    inside = np.isfinite(upper) & ~outside
    for name in order:
        low = lower[name]
        shortfall = (upper - low)[outside]
        wrong = np.sum(low[outside] > upper[outside] + tol[outside])
        stats[name].update(
            unsound=int(wrong + np.sum(low[inside] > tol[inside])),
            shortfall_p99_m=float(np.percentile(shortfall, 99)) if shortfall.size else 0.0,
            shortfall_max_m=float(shortfall.max()) if shortfall.size else 0.0,
        )
    return {
        "cases": len(cases),
        "outside": int(outside.sum()),
        "methods": {name: stats[name] for name in methods},
    }
