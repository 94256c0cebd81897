"""The DR-CVaR constraint as a distance to an inflated shape, against independent computations.

The paper's eq. drcvar_final (support R^3, one lambda shared by the samples) holds for d_min > 0
iff dist(z_i - z_j, O ⊕ S_alpha) >= d_min + theta / alpha. Checked here against: the paper's
constraint system solved as an SOCP (the largest d_min it certifies), the Minkowski sum built
by brute force from vertices (qhull), linear programs for the support function, and the
existing Wasserstein LP evaluator `riskmpc.risk.worst_case_cvar`.
"""

from __future__ import annotations

import itertools

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from riskmpc.constraints import NeighbourForecast
from riskmpc.control.certificate import InflatedForecasts, certify
from riskmpc.geometry import Polytope, box, box_point_distance, point_distance, project_point
from riskmpc.geometry.inflated import box_frame, project_inflated
from riskmpc.risk import empirical_cvar, tail_mean, worst_case_cvar
from riskmpc.types import Mode


def _random_case(rng, n_samples=None):
    size = rng.uniform(0.3, 2.0, 3)
    shape = box(size, yaw=rng.uniform(-np.pi, np.pi))
    n = int(n_samples or rng.integers(1, 7))
    samples = rng.normal(scale=rng.uniform(0.05, 0.6), size=(n, 3))
    weights = rng.dirichlet(np.ones(n)) if rng.random() < 0.5 else np.full(n, 1.0 / n)
    alpha = float(rng.choice([rng.uniform(0.05, 1.0), 1.0 / n, 0.1]))
    return size, shape, samples, weights, alpha


def _capped_simplex_vertices(caps):
    """Extreme points of {p : 1^T p = 1, 0 <= p <= caps}: all at a bound but at most one."""
    n, points = len(caps), []
    for full in itertools.product((0, 1), repeat=n):
        mass = float(np.dot(full, caps))
        for f in range(n):
            if full[f]:
                continue
            rest = 1.0 - mass
            if -1e-12 <= rest <= caps[f] + 1e-12:
                p = np.array(full, float) * caps
                p[f] = max(rest, 0.0)
                points.append(p)
        if abs(mass - 1.0) <= 1e-12:
            points.append(np.array(full, float) * caps)
    return np.array(points)


def _inflated_polytope(shape, samples, caps):
    """K = O ⊕ S by brute force: the hull of every box vertex plus every vertex of S."""
    s_vertices = _capped_simplex_vertices(caps) @ samples
    points = (shape.vertices()[:, None, :] + s_vertices[None, :, :]).reshape(-1, 3)
    hull = ConvexHull(points)
    return Polytope(hull.equations[:, :3], -hull.equations[:, 3])


def _paper_max_d_min(r, shape, samples, weights, alpha, theta):
    """The largest d_min for which eq. drcvar_final (shared lambda) is feasible at z_i - z_j = r.

    SOCP in x = (lam (m), lam_theta, t, s (n), d): max d subject to
    lam_theta theta - t alpha + sum p_n s_n <= 0, d + t - s_n <= (A r - b)^T lam - lam^T A w_n,
    lam, s >= 0, ||A^T lam|| <= 1, ||A^T lam|| <= lam_theta.
    """
    A, b = shape.A, shape.b
    m, n = A.shape[0], samples.shape[0]
    nv = m + 3 + n
    lam, lth, t, s, d = slice(0, m), m, m + 1, slice(m + 2, m + 2 + n), m + 2 + n
    rows, rhs = [], []

    def row():
        rows.append(np.zeros(nv))
        rhs.append(0.0)
        return rows[-1]

    q = row()
    q[lth], q[t], q[s] = theta, -alpha, weights
    for k in range(n):
        q = row()
        q[d], q[t], q[m + 2 + k] = 1.0, 1.0, -1.0
        q[lam] = -(A @ r - b) + A @ samples[k]
    for k in range(m):
        row()[k] = -1.0
    for k in range(n):
        row()[m + 2 + k] = -1.0
    nonneg = len(rows)
    for bound in ("one", "lam_theta"):
        q = np.zeros(nv)
        if bound == "one":
            rows.append(q)
            rhs.append(1.0)
        else:
            q[lth] = -1.0
            rows.append(q)
            rhs.append(0.0)
        for axis in range(3):
            q = np.zeros(nv)
            q[lam] = -A[:, axis]
            rows.append(q)
            rhs.append(0.0)
    cost = np.zeros(nv)
    cost[d] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(
        sp.csc_matrix((nv, nv)),
        cost,
        sp.csc_matrix(np.array(rows)),
        np.array(rhs),
        [
            clarabel.NonnegativeConeT(nonneg),
            clarabel.SecondOrderConeT(4),
            clarabel.SecondOrderConeT(4),
        ],
        settings,
    )
    solution = solver.solve()
    assert str(solution.status) == "Solved"
    return -solution.obj_val


def test_tail_mean_is_the_cvar_and_the_support_of_the_capped_hull():
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(1, 9))
        values = rng.normal(size=n)
        weights = rng.dirichlet(np.ones(n))
        alpha = float(rng.uniform(0.02, 1.0))
        np.testing.assert_allclose(
            tail_mean(values, weights, alpha), empirical_cvar(values, alpha, weights), atol=1e-12
        )
        # max p^T v over 1^T p = 1, 0 <= p <= weights / alpha (an LP, HiGHS).
        lp = linprog(
            -values,
            A_eq=np.ones((1, n)),
            b_eq=[1.0],
            bounds=list(zip(0 * weights, weights / alpha, strict=False)),
        )
        np.testing.assert_allclose(tail_mean(values, weights, alpha), -lp.fun, atol=1e-9)
    batch = rng.normal(size=(4, 5, 6))
    w = rng.dirichlet(np.ones(6), size=(4, 5))
    expected = [[empirical_cvar(batch[i, j], 0.3, w[i, j]) for j in range(5)] for i in range(4)]
    np.testing.assert_allclose(tail_mean(batch, w, 0.3), expected, atol=1e-12)


def test_projection_onto_the_inflated_shape_matches_the_brute_force_minkowski_sum():
    rng = np.random.default_rng(1)
    for _ in range(60):
        _, shape, samples, weights, alpha = _random_case(rng, n_samples=rng.integers(1, 5))
        caps = weights / alpha
        point = rng.normal(scale=2.5, size=3)
        projection = project_inflated(point, shape, samples, caps)
        expected = point_distance(point, _inflated_polytope(shape, samples, caps))
        np.testing.assert_allclose(projection.distance, expected, atol=1e-6)
        if projection.distance > 0:
            np.testing.assert_allclose(np.linalg.norm(projection.normal), 1.0, atol=1e-9)
            np.testing.assert_allclose(
                np.linalg.norm(point - projection.closest), projection.distance, atol=1e-9
            )
        else:  # inside K: no direction, and a finite one
            np.testing.assert_array_equal(projection.normal, np.zeros(3))
        # The closest point is o + W^T p with o in O and p in the capped simplex.
        p = projection.weights
        assert p.shape == caps.shape and np.all(p >= 0) and np.all(p <= caps + 1e-9)
        np.testing.assert_allclose(p.sum(), 1.0, atol=1e-9)
        o = projection.closest - samples.T @ p
        assert np.all(shape.A @ o <= shape.b + 1e-7)


def test_a_point_deep_inside_the_inflated_shape_projects_to_itself():
    shape = box(np.array([2.0, 1.0, 1.5]))
    samples, caps = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]), np.full(2, 5.0)
    point = np.array([0.3, 0.1, -0.2])
    projection = project_inflated(point, shape, samples, caps)
    assert projection.distance == 0.0
    np.testing.assert_array_equal(projection.normal, np.zeros(3))
    np.testing.assert_allclose(projection.closest, point, atol=1e-12)
    # Random samples: DAQP's proximal iterations (the Hessian is singular) leave the point
    # within a micrometre of itself.
    rng = np.random.default_rng(11)
    samples = rng.normal(scale=0.3, size=(5, 3))
    deep = project_inflated(samples.mean(axis=0) * 0.1, shape, samples, np.full(5, 2.0))
    assert deep.distance < 1e-6


def test_only_a_centred_box_is_read_as_one():
    """Each way of not being a centred box, alone, sends the shape down the general path: a
    polytope taken for a box would get the wrong closed-form support."""
    shape = box(np.array([1.0, 2.0, 0.5]), yaw=0.3)
    assert box_frame(shape.A, shape.b) is not None
    shifted = shape.b + np.array([0.1, 0, 0, -0.1, 0, 0])  # the box moved along its x axis
    skew = shape.A.copy()
    skew[3] = -skew[0] + np.array([0.2, 0.0, 0.0])  # a face not opposite its pair
    R = shape.A[:3].T
    stretched = np.vstack([2.0 * R.T, -2.0 * R.T])  # rows not unit: R^T R != I
    flat = np.array([0.5, 1.0, 0.0, 0.5, 1.0, 0.0])  # no extent along z
    for A, b in ((shape.A, shifted), (skew, shape.b), (stretched, shape.b), (shape.A, flat)):
        assert box_frame(A, b) is None
    assert box_frame(shape.A[:5], shape.b[:5]) is None
    assert box_frame(shape.A, shape.b[:5]) is None


def test_the_largest_certified_d_min_is_the_distance_to_the_inflated_shape_less_theta_over_alpha():
    """Including alpha N_s > 1 (a capped hull, not the convex hull) and unequal weights."""
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(80):
        _, shape, samples, weights, alpha = _random_case(rng)
        theta = float(rng.choice([0.0, 1e-3, rng.uniform(0.0, 0.3)]))
        r = rng.normal(scale=3.0, size=3)
        distance = project_inflated(r, shape, samples, weights / alpha).distance
        paper = _paper_max_d_min(r, shape, samples, weights, alpha, theta)
        np.testing.assert_allclose(paper, max(distance - theta / alpha, 0.0), atol=1e-6)
        checked += distance - theta / alpha > 0.05
    assert checked > 20  # most cases are the interesting ones, with a positive margin


def test_any_halfspace_is_implied_by_the_wasserstein_lp_evaluator():
    rng = np.random.default_rng(3)
    tight = 0
    for _ in range(150):
        size, shape, samples, weights, alpha = _random_case(rng)
        theta, d_min = float(rng.uniform(0.0, 0.05)), 0.3
        face = rng.random() < 0.5
        n = shape.A[rng.integers(6)] if face else rng.normal(size=3)
        n = n / np.linalg.norm(n)
        h_box = float(np.max(shape.vertices() @ n))
        offset = h_box + tail_mean(samples @ n, weights, alpha) + d_min + theta / alpha
        # A point on (or just on the safe side of) the half-space: anywhere along it, or, for a
        # face normal, straight out from the face, where the half-space is the exact constraint.
        lateral = np.zeros(3) if face else rng.normal(size=3)
        lateral -= (lateral @ n) * n
        point = (offset + rng.uniform(0.0, 1e-3)) * n + lateral
        bound = worst_case_cvar(point, shape, np.zeros(3), samples, alpha, theta, d_min, weights)
        assert bound <= 1e-7, bound
        tight += bound > -0.01
    assert tight > 20  # the half-space is not loose everywhere: many points sit at the bound


def test_box_frame_support_and_directions_are_the_closed_form_distance():
    rng = np.random.default_rng(4)
    for _ in range(50):
        size = rng.uniform(0.2, 3.0, 3)
        yaw = rng.uniform(-np.pi, np.pi)
        shape = box(size, yaw=yaw)
        frame = box_frame(shape.A, shape.b)
        points = rng.normal(scale=3.0, size=(20, 3))
        normals = frame.outward_directions(points)
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(
            frame.support(normals), np.max(normals @ shape.vertices().T, axis=1), atol=1e-12
        )
        gap = np.einsum("pk,pk->p", normals, points) - frame.support(normals)
        R = shape.A[:3].T
        outside = box_point_distance(points, size, np.zeros(3), R)
        np.testing.assert_allclose(np.where(outside > 0, gap, 0.0), outside, atol=1e-12)
    assert box_frame(np.eye(3), np.ones(3)) is None  # not a box: the general path


def _forecast(center, samples, weights, T=1, size=(2.0, 2.0, 2.0)):
    shape = box(size)
    return NeighbourForecast(
        np.tile(center, (T, 1)),
        shape.A,
        shape.b,
        np.tile(samples, (T, 1, 1)),
        np.tile(weights, (T, 1)),
    )


def test_certificate_accepts_the_exact_margin_and_rejects_just_inside_it():
    """Not a conservative check: a corner approach at the margin passes, 1 mm closer fails."""
    rng = np.random.default_rng(5)
    samples = rng.normal(scale=0.2, size=(10, 3))
    weights = np.full(10, 0.1)
    alpha, theta, d_min = 0.1, 1e-3, 0.3
    forecast = _forecast(np.zeros(3), samples, weights)
    inflated = InflatedForecasts.from_forecasts([forecast], theta, alpha, d_min, Mode.DRCVAR, 1)
    shape = box((2.0, 2.0, 2.0))
    margin = d_min + theta / alpha
    for direction in ([1.0, 1.0, 1.0], [1.0, 0.0, 0.0], [-1.0, 0.5, 0.0]):
        far = 10.0 * np.asarray(direction) / np.linalg.norm(direction)
        projection = project_inflated(far, shape, samples, weights / alpha)
        at = projection.closest + (margin + 1e-5) * projection.normal
        inside = projection.closest + (margin - 1e-3) * projection.normal
        assert certify(at[None], inflated, tolerance=1e-7).certified
        rejected = certify(inside[None], inflated, tolerance=1e-7)
        assert not rejected.certified
        np.testing.assert_allclose(rejected.slack[0, 0], -1e-3, atol=1e-6)


def test_certificate_warm_up_without_samples_is_the_deterministic_distance():
    forecast = _forecast(np.zeros(3), np.full((4, 3), 5.0), np.zeros(4))  # no samples yet
    inflated = InflatedForecasts.from_forecasts([forecast], 0.2, 0.1, 0.3, Mode.DRCVAR, 1)
    # theta and the (unused) sample slots play no part: the margin is d_min from the box.
    assert certify(np.array([[1.0 + 0.3 + 1e-4, 0.0, 0.0]]), inflated).certified
    assert not certify(np.array([[1.0 + 0.3 - 1e-3, 0.0, 0.0]]), inflated).certified


@pytest.mark.parametrize("robust", [True, False])
def test_certificate_agrees_with_the_exact_distance_on_random_plans(robust):
    rng = np.random.default_rng(6 + robust)
    T, safe, refused = 8, 0, 0
    for _ in range(20):
        samples = rng.normal(scale=0.3, size=(T, 5, 3))
        weights = rng.dirichlet(np.ones(5), size=T)
        shape = box(rng.uniform(0.5, 2.0, 3), yaw=rng.uniform(-3, 3))
        forecast = NeighbourForecast(rng.normal(size=(T, 3)), shape.A, shape.b, samples, weights)
        alpha, theta, d_min = 0.2, 0.01, 0.3
        inflated = InflatedForecasts.from_forecasts(
            [forecast], theta, alpha, d_min, Mode.DRCVAR if robust else Mode.DETERMINISTIC, T
        )
        positions = rng.normal(scale=2.5, size=(T, 3))
        certificate = certify(positions, inflated, tolerance=1e-7)
        for l in range(T):
            rel = positions[l] - forecast.centers[l]
            if robust:
                exact = project_inflated(rel, shape, samples[l], weights[l] / alpha).distance
                exact -= d_min + theta / alpha
            else:
                exact = point_distance(rel, shape) - d_min
            assert certificate.slack[0, l] <= exact + 1e-7  # a lower bound, never above
            if certificate.slack[0, l] >= -1e-7:
                assert exact >= -1e-6  # never accepts an unsafe step
            safe += exact >= 0
            refused += exact >= 0 and certificate.slack[0, l] < -1e-7
    # Conservative only where the best half-space misses by more than the exact-check band.
    assert safe > 40 and refused <= 0.1 * safe


def test_certificate_with_the_plans_normals_and_their_offsets_stays_below_the_exact_distance():
    """The QP's normals with their offsets handed in (as `_solve` does): the same slack as when
    certify computes them, and never above the exact distance to K less the margin."""
    rng = np.random.default_rng(16)
    T, alpha, theta, d_min = 8, 0.2, 0.01, 0.3
    for _ in range(20):
        samples = rng.normal(scale=0.3, size=(T, 5, 3))
        weights = rng.dirichlet(np.ones(5), size=T)
        shape = box(rng.uniform(0.5, 2.0, 3), yaw=rng.uniform(-3, 3))
        forecast = NeighbourForecast(rng.normal(size=(T, 3)), shape.A, shape.b, samples, weights)
        inflated = InflatedForecasts.from_forecasts([forecast], theta, alpha, d_min, Mode.DRCVAR, T)
        positions = rng.normal(scale=2.5, size=(T, 3))
        normals = rng.normal(size=(1, T, 3))
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
        offsets = inflated.halfspace_offsets(normals)
        given = certify(positions, inflated, normals, 1e-7, normal_offsets=offsets)
        np.testing.assert_array_equal(
            given.slack, certify(positions, inflated, normals, 1e-7).slack
        )
        for l in range(T):
            rel = positions[l] - forecast.centers[l]
            exact = project_inflated(rel, shape, samples[l], weights[l] / alpha).distance
            assert given.slack[0, l] <= exact - (d_min + theta / alpha) + 1e-7


@pytest.mark.parametrize("mode", [Mode.DRCVAR, Mode.DETERMINISTIC])
def test_certificate_is_the_exact_slack_near_the_margin_for_every_neighbour_and_step(mode):
    """Two rotated neighbours away from the origin, with other data at every step: a plan placed
    at margin + delta from each K_jl (brute force: the hull of the box's and the capped
    simplex's vertices, or the box) gets slack delta where the half-spaces fall short (the exact
    check), passes where delta >= 0, and is never credited with more than delta."""
    rng = np.random.default_rng(11)
    T, n_s, alpha, theta, d_min = 4, 5, 0.2, 0.01, 0.3
    margin = d_min + (theta / alpha if mode is Mode.DRCVAR else 0.0)
    # Sides of 0.5-4 m: a box over 2.8 m wide has half sides over 2 / half.
    shapes = [box(rng.uniform(0.5, 4.0, 3), yaw=rng.uniform(-np.pi, np.pi)) for _ in range(2)]
    forecasts = [
        NeighbourForecast(
            rng.uniform(-6.0, 6.0, size=(T, 3)),
            shape.A,
            shape.b,
            rng.normal(scale=0.05, size=(T, n_s, 3)),
            rng.dirichlet(np.ones(n_s), size=T),
        )
        for shape in shapes
    ]
    inflated = InflatedForecasts.from_forecasts(forecasts, theta, alpha, d_min, mode, T)
    for deltas in ([-0.001, -0.005, -0.01, -0.02], [0.0005, 0.002, 0.01, 0.03]):
        for j, forecast in enumerate(forecasts):
            positions = np.empty((T, 3))
            for l in range(T):
                K = shapes[j]
                if mode is Mode.DRCVAR:
                    caps = forecast.weights[l] / alpha
                    K = _inflated_polytope(shapes[j], forecast.samples[l], caps)
                # Towards a corner or an edge of K, where the half-spaces are not exact.
                far = 10.0 * np.sign(rng.normal(size=3)) + rng.normal(scale=0.5, size=3)
                closest = project_point(far, K).closest
                outward = (far - closest) / np.linalg.norm(far - closest)
                positions[l] = forecast.centers[l] + closest + (margin + deltas[l]) * outward
            certificate = certify(positions, inflated, tolerance=1e-7)
            assert certificate.exact_failed == 0
            slack = certificate.slack[j]
            assert np.all(slack <= np.asarray(deltas) + 1e-6)
            if deltas[0] < 0:
                np.testing.assert_allclose(slack, deltas, atol=1e-5)
            else:
                assert np.all(slack >= -1e-7)


def test_inside_a_box_the_direction_is_the_nearest_faces_normal_and_the_gap_its_depth():
    shape = box((2.0, 4.0, 6.0), yaw=0.7)
    frame = box_frame(shape.A, shape.b)
    R = shape.A[:3].T  # body to world
    # Body points inside, each nearest to another face: +x, -y, +z, -x.
    body = np.array([[0.8, 0.1, 0.2], [0.1, -1.9, 0.3], [-0.2, 0.5, 2.9], [-0.95, 0.0, 0.0]])
    faces = [
        np.array([1.0, 0, 0]),
        np.array([0, -1.0, 0]),
        np.array([0, 0, 1.0]),
        np.array([-1.0, 0, 0]),
    ]
    points = body @ R.T
    normals = frame.outward_directions(points)
    for point, q, face, normal in zip(points, body, faces, normals, strict=True):
        np.testing.assert_allclose(normal, R @ face, atol=1e-12)
        depth = np.min(np.array([1.0, 2.0, 3.0]) - np.abs(q))  # to the nearest face
        gap = normal @ point - frame.support(normal)
        assert gap == pytest.approx(-depth, abs=1e-12)


def test_the_projections_caps_are_refused_by_their_rule_and_a_zero_cap_is_allowed():
    shape = box((1.0, 1.0, 1.0))
    samples = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    for caps in ([1.0], [1.2, -0.1], [0.4, 0.5], [[1.0, 1.0, 1.0]]):
        with pytest.raises(ValueError) as refused:
            project_inflated(np.array([3.0, 0, 0]), shape, samples, caps)
        got = np.asarray(caps, float).reshape(-1)
        assert str(refused.value) == (f"caps must be (n,) = (2,), >= 0, summing to >= 1; got {got}")
    # A cap of 0 leaves that sample out: K is the box shifted by the other one only, to
    # x in [-1, 0] (the left-out sample would have brought it to x = 1).
    projection = project_inflated(np.array([3.0, 0, 0]), shape, samples, [0.0, 1.0])
    assert projection.distance == pytest.approx(3.0, abs=1e-7)
    np.testing.assert_allclose(projection.weights, [0.0, 1.0], atol=1e-7)
