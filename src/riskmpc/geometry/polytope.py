"""Convex polytopes in H-representation and the closed-form point-box distance (eq. obstdef)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection
from scipy.spatial.transform import Rotation

from riskmpc.types import FloatArray

# Relative tolerance for accepting a matrix as a rotation and for merging duplicate vertices.
_ROTATION_TOL = 1e-8
_VERTEX_MERGE_TOL = 1e-9
_EYE3 = np.eye(3)


def _readonly(values: Any, name: str, shape: tuple[int | None, ...]) -> FloatArray:
    """Return a finite read-only float64 copy of `values`, checking its shape (None = any)."""
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a numeric array of shape {shape}") from err
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must contain only finite values")
    array.setflags(write=False)
    return array


def _points(points: Any, name: str = "points") -> tuple[FloatArray, bool]:
    """Return `points` as an (n, 3) float64 array and whether the input was a single (3,) point."""
    array = np.asarray(points, dtype=np.float64)
    single = array.shape == (3,)
    array = np.atleast_2d(array)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (3,) or (n, 3), got {np.shape(points)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must contain only finite values")
    return array, single


@dataclass(frozen=True, eq=False)  # eq=False: element-wise array comparison has no single truth
class Polytope:
    """Convex polytope O = {p in R^3 : A p <= b} (paper eq. obstdef).

    Rows need not be normalised; `box` returns unit normals. The polytope may be unbounded
    (a half-space is allowed); only `vertices` requires it to be bounded.

    Attributes:
        A: Outward face normals, shape (m, 3), read-only.
        b: Offsets, shape (m,), m; read-only.
    """

    A: FloatArray
    b: FloatArray

    def __post_init__(self) -> None:
        """Validate A and b and store them as read-only float64 copies."""
        A = _readonly(self.A, "A", (None, 3))
        b = _readonly(self.b, "b", (None,))
        if A.shape[0] < 1:
            raise ValueError("A must have at least one row (m >= 1)")
        if b.shape[0] != A.shape[0]:
            raise ValueError(f"b must have shape ({A.shape[0]},) to match A, got {b.shape}")
        if np.any(np.linalg.norm(A, axis=1) == 0.0):
            raise ValueError("A must not contain an all-zero row")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)

    @property
    def n_faces(self) -> int:
        """Number of half-spaces m."""
        return int(self.A.shape[0])

    def translate(self, offset: Any) -> Polytope:
        """Return O + offset = {p : A p <= b + A offset}.

        Args:
            offset: Translation, shape (3,), m.
        """
        offset_arr = _readonly(offset, "offset", (3,))
        return Polytope(self.A, self.b + self.A @ offset_arr)

    def contains(self, points: Any, tol: float = 1e-9) -> bool | np.ndarray:
        """Whether points satisfy A p <= b + tol.

        Args:
            points: Shape (3,) or (n, 3), m.
            tol: Slack on every row, in the units of b (m for unit normals); >= 0.

        Returns:
            A bool for a (3,) input, else a bool array of shape (n,).
        """
        if not np.isfinite(tol) or tol < 0.0:
            raise ValueError(f"tol must be finite and >= 0, got {tol}")
        pts, single = _points(points)
        inside = np.all(pts @ self.A.T <= self.b + tol, axis=1)
        return bool(inside[0]) if single else inside

    def vertices(self) -> FloatArray:
        """Vertices of a bounded, full-dimensional polytope, shape (k, 3), m.

        The interior point qhull needs is the Chebyshev centre, from an LP.

        Raises:
            ValueError: If the polytope is empty, flat or unbounded.
        """
        if not _is_bounded(self.A):
            raise ValueError("the polytope must be bounded to have vertices")
        centre, radius = _chebyshev_centre(self.A, self.b)
        if radius <= _VERTEX_MERGE_TOL * max(1.0, float(np.abs(self.b).max())):
            raise ValueError("the polytope must have a non-empty interior to have vertices")
        halfspaces = np.hstack([self.A, -self.b[:, None]])
        points = HalfspaceIntersection(halfspaces, centre).intersections
        return _merge_duplicates(points)


def _chebyshev_centre(A: FloatArray, b: FloatArray) -> tuple[FloatArray, float]:
    """Centre and radius of the largest ball in {A p <= b}: max r s.t. A p + r ||a_i|| <= b."""
    norms = np.linalg.norm(A, axis=1)
    cost = np.array([0.0, 0.0, 0.0, -1.0])
    result = linprog(
        cost,
        A_ub=np.hstack([A, norms[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * 3 + [(0.0, None)],
        method="highs",
    )
    if result.status != 0:
        raise ValueError("the polytope must be non-empty and bounded to have vertices")
    return result.x[:3], float(result.x[3])


def _is_bounded(A: FloatArray) -> bool:
    """Whether {A p <= b} is bounded, i.e. its recession cone {d : A d <= 0} is {0}.

    By Stiemke's lemma this holds iff rank(A) = 3 and some y > 0 has A^T y = 0; scaling y
    makes y >= 1 an equivalent LP feasibility test.
    """
    if np.linalg.matrix_rank(A) < 3:
        return False
    m = A.shape[0]
    result = linprog(
        np.zeros(m), A_eq=A.T, b_eq=np.zeros(3), bounds=[(1.0, None)] * m, method="highs"
    )
    return bool(result.status == 0)


def _merge_duplicates(points: FloatArray) -> FloatArray:
    """Drop points closer than a relative tolerance to an earlier one (degenerate vertices)."""
    scale = max(1.0, float(np.abs(points).max()))
    kept: list[FloatArray] = []
    for point in points:
        if all(np.linalg.norm(point - other) > _VERTEX_MERGE_TOL * scale for other in kept):
            kept.append(point)
    return np.array(kept)


def _rotation_matrix(rotation: Any, name: str) -> FloatArray:
    """Validate a proper rotation (3x3 array or scipy Rotation) and return its matrix."""
    if isinstance(rotation, Rotation):
        if not rotation.single:
            raise ValueError(f"{name} must be a single rotation, not a stack")
        rotation = rotation.as_matrix()
    matrix = _readonly(rotation, name, (3, 3))
    # Plain max/abs instead of np.allclose: this runs on every simulator distance query.
    orthonormal = np.abs(matrix.T @ matrix - _EYE3).max() <= _ROTATION_TOL
    if not orthonormal or abs(np.linalg.det(matrix) - 1.0) > _ROTATION_TOL:
        raise ValueError(f"{name} must be orthonormal with determinant +1")
    return matrix


def yaw_matrix(yaw: float) -> FloatArray:
    """The rotation about +z by `yaw` [rad], (3, 3): scipy's `from_euler("z", yaw)`, in closed
    form (this runs once per neighbour and period)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _box_frame(
    size: Any, center: Any, rotation: Any, rotation_name: str
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Validated half extents (3,), centre (3,) and body-to-world rotation (3, 3) of a box."""
    half = 0.5 * _readonly(size, "size", (3,))
    if np.any(half <= 0.0):
        raise ValueError(f"size must be > 0 in every axis, got {2.0 * half}")
    centre = _readonly(center, "center", (3,))
    matrix = np.eye(3) if rotation is None else _rotation_matrix(rotation, rotation_name)
    return half, centre, matrix


def box(
    size: Any,
    center: Any = (0.0, 0.0, 0.0),
    yaw: float = 0.0,
    rotation: Any = None,
) -> Polytope:
    """Rotated box as a polytope with six unit-normal rows.

    Args:
        size: Full side lengths along the body x, y, z axes, shape (3,), m; each > 0.
        center: Box centre in the world frame, shape (3,), m.
        yaw: Rotation about the world +z axis, rad; ignored when `rotation` is given.
        rotation: Body-to-world rotation, a 3x3 matrix or a scipy Rotation; overrides `yaw`.

    Returns:
        {p : A p <= b} whose rows are +-(body axes) with b = half size + A center.
    """
    if rotation is None:
        if not np.isfinite(yaw):
            raise ValueError(f"yaw must be finite, got {yaw}")
        rotation = yaw_matrix(float(yaw))
    half, centre, matrix = _box_frame(size, center, rotation, "rotation")
    # Columns of the rotation are the body axes in the world frame, i.e. the face normals.
    A = np.vstack([matrix.T, -matrix.T])
    b = np.concatenate([half, half]) + A @ centre
    return Polytope(A, b)


def box_point_distance(
    points: Any,
    size: Any,
    center: Any,
    rotation_matrix: Any = None,
) -> FloatArray | float:
    """Exact Euclidean distance from points to a solid rotated box (0 inside), closed form.

    In body coordinates q = R^T (p - c) the distance is || max(|q| - half, 0) ||.

    Args:
        points: Query points, shape (3,) or (n, 3), m.
        size: Full side lengths, shape (3,), m; each > 0.
        center: Box centre, shape (3,), m.
        rotation_matrix: Body-to-world rotation (3, 3); identity when None.

    Returns:
        A float for a (3,) input, else distances of shape (n,), m.
    """
    pts, single = _points(points)
    half, centre, matrix = _box_frame(size, center, rotation_matrix, "rotation_matrix")
    local = (pts - centre) @ matrix
    excess = np.maximum(np.abs(local) - half, 0.0)
    distance = np.linalg.norm(excess, axis=1)
    return float(distance[0]) if single else distance


def boxes_distance(offsets: FloatArray, rotations: FloatArray, halves: FloatArray) -> FloatArray:
    """dist(offset, box) for offsets (F, ..., 3) from F centred boxes {R q : |q| <= half} with
    rotations R (F, 3, 3) and half extents (F, 3): ||max(|R^T p| - half, 0)|| [m], (F, ...)."""
    if offsets.size == 0:
        return np.zeros(offsets.shape[:-1])
    F = offsets.shape[0]
    # A batched matmul and a plain sum of squares: 2-3x faster than einsum and norm at the
    # few hundred points of a period, where this runs in every check.
    local = offsets.reshape(F, -1, 3) @ rotations
    excess = np.maximum(np.abs(local) - halves[:, None, :], 0.0)
    return cast(FloatArray, np.sqrt((excess * excess).sum(axis=-1)).reshape(offsets.shape[:-1]))


def yawed_box_distance(offsets: FloatArray, yaws: FloatArray, halves: FloatArray) -> FloatArray:
    """dist(offset, box) for offsets (M, S, 3) from boxes with half extents halves (M, 3) turned
    by yaws (M, S) about z: the offset in the box's body frame (the inverse yaw rotation),
    then ||max(|q| - half, 0)||."""
    c, s = np.cos(yaws), np.sin(yaws)
    x, y, z = offsets[..., 0], offsets[..., 1], offsets[..., 2]
    local = np.stack([c * x + s * y, -s * x + c * y, z], axis=-1)
    excess = np.maximum(np.abs(local) - halves[:, None, :], 0.0)
    return cast(FloatArray, np.linalg.norm(excess, axis=-1))
