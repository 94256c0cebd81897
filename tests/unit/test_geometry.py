"""Tests of riskmpc.geometry against brute-force enumeration and closed forms."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from riskmpc.geometry import (
    Polytope,
    box,
    box_point_distance,
    point_distance,
    point_distances,
    polytope_distance,
    project_point,
)

TOL = 1e-8


def _hull_polytope(points: np.ndarray) -> tuple[Polytope, np.ndarray]:
    """H-representation of conv(points) from qhull (inside: normal . x + offset <= 0)."""
    hull = ConvexHull(points)
    return Polytope(hull.equations[:, :3], -hull.equations[:, 3]), points[hull.vertices]


def _random_hull(rng: np.random.Generator) -> tuple[Polytope, np.ndarray]:
    points = rng.normal(size=(rng.integers(6, 15), 3)) * rng.uniform(0.3, 2.0, 3)
    return _hull_polytope(points + rng.normal(size=3))


def _box_corners(size: np.ndarray, center: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=3)))
    return center + (signs * (0.5 * size)) @ rotation.T


def _brute_distance(p: np.ndarray, A: np.ndarray, b: np.ndarray, vertices: np.ndarray) -> float:
    """Exact distance by enumerating projections onto every face plane, edge line and vertex.

    The true projection lies in the relative interior of one face, edge or vertex, where it
    equals the projection onto that face's affine hull; every other feasible candidate is
    farther, so the minimum over feasible candidates is the distance.
    """
    if np.all(A @ p <= b):
        return 0.0
    candidates = [v for v in vertices]
    for i in range(len(b)):
        a = A[i]
        candidates.append(p - (a @ p - b[i]) / (a @ a) * a)
    for i, j in itertools.combinations(range(len(b)), 2):
        N = A[[i, j]]
        gram = N @ N.T
        if np.linalg.cond(gram) > 1e10:
            continue
        candidates.append(p - N.T @ np.linalg.solve(gram, N @ p - b[[i, j]]))
    cands = np.array(candidates)
    feasible = np.all(cands @ A.T <= b + 1e-10, axis=1)
    return float(np.min(np.linalg.norm(cands[feasible] - p, axis=1)))


def _random_query(rng: np.random.Generator, center: np.ndarray) -> np.ndarray:
    return center + rng.normal(size=3) * rng.choice([0.05, 0.5, 1.5, 4.0])


def test_point_distance_matches_brute_force_on_random_polytopes() -> None:
    rng = np.random.default_rng(0)
    n_outside = 0
    for _ in range(40):
        poly, verts = _random_hull(rng)
        for _ in range(5):
            p = _random_query(rng, verts.mean(axis=0))
            expected = _brute_distance(p, poly.A, poly.b, verts)
            n_outside += expected > 0.0
            np.testing.assert_allclose(point_distance(p, poly), expected, atol=TOL)
    assert n_outside > 100


def test_point_distance_matches_brute_force_on_rotated_boxes() -> None:
    rng = np.random.default_rng(1)
    for _ in range(100):
        size = rng.uniform(0.1, 3.0, 3)
        center = rng.normal(size=3)
        rotation = Rotation.random(random_state=rng).as_matrix()
        poly = box(size, center, rotation=rotation)
        p = _random_query(rng, center)
        expected = _brute_distance(p, poly.A, poly.b, _box_corners(size, center, rotation))
        np.testing.assert_allclose(point_distance(p, poly), expected, atol=TOL)
        np.testing.assert_allclose(
            box_point_distance(p, size, center, rotation), expected, atol=1e-12
        )


def test_closed_form_box_distance_matches_qp_vectorised() -> None:
    rng = np.random.default_rng(2)
    size = np.array([0.5, 1.2, 0.3])
    center = np.array([1.0, -2.0, 0.5])
    rotation = Rotation.random(random_state=rng).as_matrix()
    points = center + 0.5 * rng.normal(size=(200, 3))
    closed = box_point_distance(points, size, center, rotation)
    assert closed.shape == (200,)
    assert np.any(closed == 0.0) and np.any(closed > 0.5)
    np.testing.assert_allclose(
        closed, point_distances(points, box(size, center, rotation=rotation)), atol=TOL
    )


def test_closed_form_box_distance_known_values() -> None:
    # Unit cube at the origin: face, edge and corner regions, and the inside.
    size, center = np.ones(3), np.zeros(3)
    points = np.array([[1.5, 0, 0], [1.5, 1.5, 0], [1.5, 1.5, 1.5], [0.2, -0.3, 0.1]])
    expected = [1.0, np.sqrt(2.0), np.sqrt(3.0), 0.0]
    np.testing.assert_allclose(box_point_distance(points, size, center), expected, atol=1e-15)
    rot = Rotation.from_euler("z", np.pi / 4).as_matrix()
    # The rotated cube's corner points along +x at distance sqrt(0.5) from the centre.
    np.testing.assert_allclose(
        box_point_distance([2.0, 0.0, 0.0], [1.0, 1.0, 1.0], center, rot), 2.0 - np.sqrt(0.5)
    )


def test_projection_is_feasible_and_dual_certifies_distance() -> None:
    rng = np.random.default_rng(3)
    n_checked = 0
    for _ in range(30):
        poly, verts = _random_hull(rng)
        for _ in range(5):
            p = _random_query(rng, verts.mean(axis=0))
            proj = project_point(p, poly)
            expected = _brute_distance(p, poly.A, poly.b, verts)
            lam = proj.dual
            assert lam.shape == (poly.n_faces,)
            assert np.all(lam >= 0.0)
            assert np.all(poly.A @ proj.closest <= poly.b + 1e-9)
            np.testing.assert_allclose(np.linalg.norm(p - proj.closest), expected, atol=TOL)
            if expected == 0.0:
                np.testing.assert_array_equal(lam, 0.0)
                np.testing.assert_array_equal(proj.closest, p)
                continue
            n_checked += 1
            norm = np.linalg.norm(poly.A.T @ lam)
            assert norm <= 1.0 + 1e-9
            np.testing.assert_allclose(norm, 1.0, atol=1e-9)
            np.testing.assert_allclose((poly.A @ p - poly.b) @ lam, expected, atol=TOL)
    assert n_checked > 50


def test_dual_certificate_on_box_face_edge_corner() -> None:
    poly = box([2.0, 2.0, 2.0])  # unit normals, half size 1
    for p, active in [([3.0, 0, 0], [0]), ([3.0, 3.0, 0], [0, 1]), ([2.0, -2.0, 2.0], [0, 2, 4])]:
        proj = project_point(np.array(p), poly)
        expected = np.zeros(6)
        diff = np.array(p) - np.clip(p, -1.0, 1.0)
        # With orthonormal rows, A^T lambda = (p - r)/d fixes lambda on the active faces.
        expected[active] = np.abs(diff[np.array(active) % 3]) / np.linalg.norm(diff)
        np.testing.assert_allclose(proj.dual, expected, atol=1e-9)


def test_weak_duality_random_dual_feasible_points() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        poly, verts = _random_hull(rng)
        p = verts.mean(axis=0) + rng.normal(size=3) * 2.0
        distance = point_distance(p, poly)
        lam = rng.exponential(size=(500, poly.n_faces)) * (rng.random((500, poly.n_faces)) < 0.3)
        norms = np.linalg.norm(lam @ poly.A, axis=1)
        lam = lam[norms > 0] / norms[norms > 0, None] * rng.random((np.sum(norms > 0), 1))
        dual_values = lam @ (poly.A @ p - poly.b)
        assert np.all(dual_values <= distance + 1e-9)


def _brute_polytope_distance(va: np.ndarray, vb: np.ndarray) -> float:
    """Distance of the origin to conv(va - vb), the Minkowski difference, by enumeration."""
    diffs = (va[:, None, :] - vb[None, :, :]).reshape(-1, 3)
    diff_poly, diff_verts = _hull_polytope(diffs)
    return _brute_distance(np.zeros(3), diff_poly.A, diff_poly.b, diff_verts)


_FRESH_PROCESS_DUALS = """
import sys, numpy as np
from riskmpc.geometry import box, project_point
points = np.array(eval(sys.stdin.read()))
target = box(np.array([2.0, 2.0, 100.0]))
print([[float(v).hex() for v in project_point(p, target).dual] for p in points])
"""


def test_results_do_not_depend_on_earlier_solves() -> None:
    """Bitwise the same duals after unrelated solves as in a fresh interpreter.

    A reused conic solver once gave answers that differed (by ~1e-8) depending on whether it
    had solved a problem of the same size before, and the nonconvex MPC turned that into runs
    whose outcome depended on the earlier runs in the same process.
    """
    rng = np.random.default_rng(7)
    target = box(np.array([2.0, 2.0, 100.0]))
    points = rng.normal(scale=4.0, size=(10, 3)) + np.array([3.0, 0.0, 0.0])
    for _ in range(5):
        project_point(rng.normal(scale=4.0, size=3), box(rng.uniform(0.5, 3.0, 3)))
    here = [[float(v).hex() for v in project_point(p, target).dual] for p in points]
    fresh = subprocess.run(
        [sys.executable, "-c", _FRESH_PROCESS_DUALS],
        input=repr(points.tolist()),
        capture_output=True,
        text=True,
        check=True,
    )
    assert fresh.stdout.strip() == str(here)


def test_polytope_distance_matches_minkowski_brute_force() -> None:
    rng = np.random.default_rng(5)
    n_zero = 0
    for _ in range(40):
        P, vp = _random_hull(rng)
        Q, vq = _random_hull(rng)
        shift = rng.normal(size=3) * rng.choice([0.5, 3.0])
        Q, vq = Q.translate(shift), vq + shift
        expected = _brute_polytope_distance(vp, vq)
        n_zero += expected == 0.0
        np.testing.assert_allclose(polytope_distance(P, Q), expected, atol=TOL)
    assert 0 < n_zero < 40


def test_polytope_distance_boxes_touching_and_apart() -> None:
    P = box([1.0, 1.0, 1.0])
    for gap in [-0.2, 0.0, 1e-6, 0.3, 2.5]:
        Q = box([1.0, 1.0, 1.0], center=[1.0 + gap, 0.2, -0.1])
        distance = polytope_distance(P, Q)
        np.testing.assert_allclose(distance, max(gap, 0.0), atol=1e-9)
        assert (distance == 0.0) == (gap <= 0.0)  # contact is reported as an exact zero


def test_box_yaw_equals_rotation_matrix_and_scipy_rotation() -> None:
    size, center, yaw = [0.4, 0.7, 0.2], [1.0, 2.0, -0.5], 0.83
    by_yaw = box(size, center, yaw=yaw)
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    for rotation in (rz, Rotation.from_euler("z", yaw)):
        other = box(size, center, yaw=5.0, rotation=rotation)  # rotation overrides yaw
        np.testing.assert_allclose(other.A, by_yaw.A, atol=1e-14)
        np.testing.assert_allclose(other.b, by_yaw.b, atol=1e-14)


def test_box_rows_are_unit_normals_and_vertices_are_corners() -> None:
    rng = np.random.default_rng(6)
    size = np.array([0.3, 1.0, 2.0])
    center = rng.normal(size=3)
    rotation = Rotation.random(random_state=rng).as_matrix()
    poly = box(size, center, rotation=rotation)
    assert poly.n_faces == 6
    np.testing.assert_allclose(np.linalg.norm(poly.A, axis=1), 1.0)
    corners = _box_corners(size, center, rotation)
    verts = poly.vertices()
    assert verts.shape == (8, 3)
    gaps = np.linalg.norm(verts[:, None, :] - corners[None, :, :], axis=2)
    np.testing.assert_allclose(gaps.min(axis=1), 0.0, atol=1e-9)
    np.testing.assert_allclose(gaps.min(axis=0), 0.0, atol=1e-9)


def test_vertices_of_hull_and_degenerate_apex() -> None:
    rng = np.random.default_rng(7)
    poly, verts = _random_hull(rng)
    found = poly.vertices()
    assert found.shape == verts.shape
    gaps = np.linalg.norm(found[:, None, :] - verts[None, :, :], axis=2)
    np.testing.assert_allclose(gaps.min(axis=0), 0.0, atol=1e-9)
    # Square pyramid: four faces meet at the apex, which must be reported once.
    pyramid = np.array([[1, 1, 0], [1, -1, 0], [-1, 1, 0], [-1, -1, 0], [0, 0, 1.0]])
    A = np.array([[0, 0, -1.0], [1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]])
    found = Polytope(A, np.array([0.0, 1, 1, 1, 1])).vertices()
    assert found.shape == (5, 3)
    np.testing.assert_allclose(np.sort(found, axis=0), np.sort(pyramid, axis=0), atol=1e-9)


def test_translate_and_contains() -> None:
    rng = np.random.default_rng(8)
    poly, verts = _random_hull(rng)
    offset = np.array([0.5, -1.0, 2.0])
    moved = poly.translate(offset)
    points = verts.mean(axis=0) + rng.normal(size=(300, 3))
    inside = poly.contains(points)
    assert inside.dtype == bool and inside.shape == (300,) and 0 < inside.sum() < 300
    np.testing.assert_array_equal(moved.contains(points + offset), inside)
    np.testing.assert_array_equal(inside, np.all(points @ poly.A.T <= poly.b + 1e-9, axis=1))
    assert box([1, 1, 1]).contains(np.zeros(3)) is True
    assert box([1, 1, 1]).contains([0.5 + 1e-10, 0, 0]) is True
    assert box([1, 1, 1]).contains([0.5 + 1e-10, 0, 0], tol=0.0) is False


def test_polytope_arrays_are_read_only_copies() -> None:
    A = np.vstack([np.eye(3), -np.eye(3)])
    b = np.ones(6)
    poly = Polytope(A, b)
    A[0, 0] = 5.0
    assert poly.A[0, 0] == 1.0 and poly.A.dtype == np.float64
    with pytest.raises(ValueError):
        poly.b[0] = 2.0


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: Polytope(np.ones((4, 2)), np.ones(4)), "A"),
        (lambda: Polytope(np.ones((0, 3)), np.ones(0)), "A"),
        (lambda: Polytope(np.ones((4, 3)), np.ones(3)), "b"),
        (lambda: Polytope(np.full((1, 3), np.nan), np.ones(1)), "A"),
        (lambda: Polytope(np.ones((1, 3)), [np.inf]), "b"),
        (lambda: box([1.0, -1.0, 1.0]), "size"),
        (lambda: box([1.0, 1.0]), "size"),
        (lambda: box([1.0, 1.0, 1.0], center=[0.0, np.nan, 0.0]), "center"),
        (lambda: box([1.0, 1.0, 1.0], yaw=np.inf), "yaw"),
        (lambda: box([1.0, 1.0, 1.0], rotation=2.0 * np.eye(3)), "rotation"),
        (lambda: box([1.0, 1.0, 1.0], rotation=-np.eye(3)), "rotation"),
        (lambda: box_point_distance(np.ones((2, 2)), [1, 1, 1], [0, 0, 0]), "points"),
        (lambda: box_point_distance(np.ones(3), [1, 1, 0], [0, 0, 0]), "size"),
        (lambda: box_point_distance(np.ones(3), [1, 1, 1], [0, 0, 0], np.ones((3, 3))), "rotation"),
        (lambda: box([1, 1, 1]).translate([1.0, 2.0]), "offset"),
        (lambda: box([1, 1, 1]).contains(np.ones((2, 4))), "points"),
        (lambda: project_point(np.ones(2), box([1, 1, 1])), "point"),
        (lambda: point_distances(np.ones(3), box([1, 1, 1])), "points"),
        (lambda: Polytope(np.array([[0.0, 0.0, 1.0]]), np.ones(1)).vertices(), "bounded"),
        (
            lambda: project_point(np.ones(3), Polytope([[1.0, 0, 0], [-1.0, 0, 0]], [-1.0, -1.0])),
            "empty",
        ),
    ],
)
def test_bad_inputs_raise_value_error_naming_the_field(call, field) -> None:
    with pytest.raises(ValueError, match=field):
        call()
