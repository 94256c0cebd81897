"""Polytopic obstacle shapes and exact distances (paper eqs. obstdef, DistanceDefinition)."""

from __future__ import annotations

from riskmpc.geometry.distance import (
    Projection,
    point_distance,
    point_distances,
    polytope_distance,
    project_point,
)
from riskmpc.geometry.polytope import Polytope, box, box_point_distance

__all__ = [
    "Polytope",
    "Projection",
    "box",
    "box_point_distance",
    "point_distance",
    "point_distances",
    "polytope_distance",
    "project_point",
]
