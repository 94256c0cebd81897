"""Reciprocal half-spaces: every pair of robots keeps to its own side of one shared plane.

The paper's constraint keeps robot i away from where it *predicts* robot j to be. When every
robot of a crowd re-plans at once, nothing in it stops i and j from both moving into the gap
between their previous plans. So each pair (i, j) also shares a plane per horizon step l, built
by both robots from the same data: the two plans they last shared, p_i(l) and p_j(l) (or, without
shared plans, both robots' present positions), and both shapes. With M_ij the smallest box,
aligned with the world axes, that holds both robots' boxes, D = p_i - p_j, n the outward normal
of M_ij through D's closest point, G = h_M(n) + d_min and s = n^T D:

    i keeps  n^T z_i(l) >= n^T (p_i + p_j) / 2 + min(G, s) / 2,
    j keeps  n^T z_j(l) <= n^T (p_i + p_j) / 2 - min(G, s) / 2   (the same plane, from j's side).

Both together give n^T (z_i - z_j) >= min(G, s), so dist(z_i - z_j, O_j) >= d_min whenever the
plans they came from were that far apart (O_j ⊆ M_ij), and the plans i and j just shared satisfy
their own rows: the committed plans of a crowd stay mutually clear however many robots re-plan
at once (as linear safe corridors and buffered Voronoi cells do), and a committed plan continued
is always a fallback the others have planned around.
"""

from __future__ import annotations

import numpy as np

from riskmpc.geometry.inflated import box_normals
from riskmpc.types import FloatArray

__all__ = ["aligned_half", "reciprocal_halfspaces", "restored"]


def aligned_half(rotation: FloatArray, half: FloatArray) -> FloatArray:
    """Half extents of the world-axis-aligned box that holds a box {R q : |q| <= half}, (..., 3)."""
    aligned: FloatArray = np.einsum("...km,...m->...k", np.abs(rotation), half)
    return aligned


def reciprocal_halfspaces(
    own_plan: FloatArray,
    own_half: FloatArray,
    plans: FloatArray,
    halves: FloatArray,
    d_min: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The rows n_jl^T z_i(l) >= c_jl of robot i's side of every shared plane.

    Args:
        own_plan: p_i(l), l = 1..T: robot i's last shared plan continued one step [m], (T, 3).
        own_half: Robot i's world-aligned half extents [m], (3,).
        plans: p_j(l) of each neighbour [m], (J, T, 3).
        halves: Each neighbour's world-aligned half extents [m], (J, 3).
        d_min: The safety margin d_min [m].

    Returns:
        Unit normals n_jl (J, T, 3), offsets c_jl (J, T) [m], and each robot's half of the
        shortfall max(G - s, 0) / 2 [m], (J, T): what it gives back of the gap when the plans
        it came from were closer than G (`restored`).
    """
    box = np.maximum(own_half[None], halves)[:, None, :]  # M_ij, (J, 1, 3)
    gap = own_plan[None] - plans
    normals = box_normals(gap, box)
    separation = np.einsum("jtk,jtk->jt", normals, gap)
    needed = np.einsum("jtk,jtk->jt", np.abs(normals), np.broadcast_to(box, gap.shape)) + d_min
    middle = np.einsum("jtk,jtk->jt", normals, own_plan[None] + plans) / 2
    shortfall = np.maximum(needed - separation, 0.0) / 2
    return normals, middle + np.minimum(needed, separation) / 2, shortfall


def restored(horizon: int) -> FloatArray:
    """The share of its half of a shortfall a robot gives back by step l = 1..T, (T,): none at
    once, all of it from the middle of the horizon on. Both robots of a pair give back theirs,
    so a pair whose plans came too close (one of them braked by its law, which knows no
    planes) is apart by G again half a horizon later."""
    return np.minimum(np.arange(1, horizon + 1) / max(horizon / 2, 1.0), 1.0)
