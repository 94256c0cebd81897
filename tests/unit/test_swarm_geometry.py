"""The swarm layer's geometry against independent computations: the reciprocal half-spaces,
the closed-form bounds of the far neighbours, and the exact check on degenerate samples."""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from riskmpc.constraints import NeighbourForecast
from riskmpc.control.halfspace_problem import FarNeighbours, HalfspaceProblem
from riskmpc.control.neighbourhood import split_neighbours
from riskmpc.control.reciprocal import aligned_half, reciprocal_halfspaces, restored
from riskmpc.geometry import Polytope, box, box_point_distance, point_distance
from riskmpc.geometry.inflated import box_frame, inflated_distance
from riskmpc.geometry.polytope import boxes_distance, yaw_matrix
from riskmpc.types import Mode


def test_yaw_matrix_is_scipys_rotation_about_z():
    for yaw in np.random.default_rng(0).uniform(-7, 7, 20):
        np.testing.assert_allclose(
            yaw_matrix(yaw), Rotation.from_euler("z", yaw).as_matrix(), atol=1e-15
        )


def _aabb(size, yaw):
    """Half extents of the world-aligned box around a yawed box, from its corners."""
    corners = box(size, yaw=yaw).vertices()
    return np.abs(corners).max(axis=0)


def test_aligned_half_holds_the_rotated_box():
    rng = np.random.default_rng(1)
    for _ in range(20):
        size, yaw = rng.uniform(0.2, 3.0, 3), rng.uniform(-np.pi, np.pi)
        np.testing.assert_allclose(
            aligned_half(yaw_matrix(yaw), size / 2), _aabb(size, yaw), atol=1e-12
        )


def _pair(rng, T=6):
    size_i, size_j = rng.uniform(0.5, 2.0, 3), rng.uniform(0.5, 2.0, 3)
    yaw_i, yaw_j = rng.uniform(-0.3, 0.3, 2)
    p_i = rng.normal(scale=2.0, size=(T, 3))
    p_j = p_i + rng.normal(scale=2.0, size=(T, 3))
    return size_i, yaw_i, p_i, size_j, yaw_j, p_j


def test_both_robots_build_the_same_plane_and_their_old_plans_keep_it():
    """Computed independently by each robot, the rows are one plane seen from its two sides,
    with the gap min(G, s) between them; each robot's own last plan meets its row exactly or
    with room (so the plan continued is always feasible)."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        size_i, yaw_i, p_i, size_j, yaw_j, p_j = _pair(rng)
        half_i = aligned_half(yaw_matrix(yaw_i), size_i / 2)
        half_j = aligned_half(yaw_matrix(yaw_j), size_j / 2)
        n_i, c_i, short_i = reciprocal_halfspaces(p_i, half_i, p_j[None], half_j[None], 0.3)
        n_j, c_j, short_j = reciprocal_halfspaces(p_j, half_j, p_i[None], half_i[None], 0.3)
        np.testing.assert_allclose(n_i, -n_j, atol=1e-12)
        gap = c_i + c_j  # n^T z_i >= c_i and n^T z_j <= -c_j
        separation = np.einsum("tk,tk->t", n_i[0], p_i - p_j)
        assert np.all(gap <= separation + 1e-12)
        assert np.all(np.einsum("tk,tk->t", n_i[0], p_i) >= c_i[0] - 1e-12)
        assert np.all(np.einsum("tk,tk->t", n_j[0], p_j) >= c_j[0] - 1e-12)
        # Where the plans were closer than G, each gives back half of it: then they are G
        # apart along n, which is the box distance d_min (dist(D, M) = n^T D - h_M(n)).
        np.testing.assert_allclose(short_i, short_j, atol=1e-12)
        box = np.maximum(half_i, half_j)
        G = np.abs(n_i[0]) @ box + 0.3
        np.testing.assert_allclose(gap[0] + short_i[0] + short_j[0], G, atol=1e-12)


def test_plans_on_their_own_sides_keep_both_boxes_d_min_apart():
    """Any two positions on their sides of the plane are at least d_min from the other's box
    (closed-form point-box distance, both directions), whenever the plans the plane came from
    were that far apart."""
    rng = np.random.default_rng(3)
    d_min, checked = 0.3, 0
    for _ in range(300):
        size_i, yaw_i, p_i, size_j, yaw_j, p_j = _pair(rng, T=1)
        half_i = aligned_half(yaw_matrix(yaw_i), size_i / 2)
        half_j = aligned_half(yaw_matrix(yaw_j), size_j / 2)
        n, c_i, _ = reciprocal_halfspaces(p_i, half_i, p_j[None], half_j[None], d_min)
        _, c_j, _ = reciprocal_halfspaces(p_j, half_j, p_i[None], half_i[None], d_min)
        M = np.maximum(half_i, half_j)
        if box_point_distance(p_i[0] - p_j[0], 2 * M, np.zeros(3)) < d_min:
            continue  # the plans were too close: the rows only keep them no closer
        n = n[0, 0]
        for _ in range(5):
            # Random points pushed onto their sides of the plane (on it, or beyond it).
            z_i = p_i[0] + rng.normal(scale=1.0, size=3)
            z_j = p_j[0] + rng.normal(scale=1.0, size=3)
            z_i += max(0.0, c_i[0, 0] - n @ z_i) * n + rng.uniform(0, 0.2) * n
            z_j -= max(0.0, c_j[0, 0] + n @ z_j) * n
            R_i, R_j = yaw_matrix(yaw_i), yaw_matrix(yaw_j)
            assert box_point_distance(z_i - z_j, size_j, np.zeros(3), R_j) >= d_min - 1e-9
            assert box_point_distance(z_j - z_i, size_i, np.zeros(3), R_i) >= d_min - 1e-9
            checked += 1
    assert checked > 500


def _forecast(rng, center, n_s=5, T=4, spread=0.3, warm=False):
    shape = box(rng.uniform(0.5, 2.0, 3), yaw=rng.uniform(-np.pi, np.pi))
    samples = rng.normal(scale=spread, size=(T, n_s, 3))
    weights = np.zeros((T, n_s)) if warm else rng.dirichlet(np.ones(n_s), size=T)
    return NeighbourForecast(
        np.asarray(center, float) + rng.normal(scale=0.5, size=(T, 3)),
        shape.A,
        shape.b,
        samples,
        weights,
    )


def _capped_hull_points(weights, samples, alpha):
    """The extreme points of S_alpha = {sum p_n w_n : sum p = 1, 0 <= p <= pi / alpha}: the
    caps filled greedily in every order of the atoms."""
    import itertools

    caps, points = weights / alpha, []
    for order in itertools.permutations(range(len(weights))):
        p, mass = np.zeros(len(weights)), 1.0
        for k in order:
            p[k] = min(caps[k], mass)
            mass -= p[k]
        points.append(p @ samples)
    return np.array(points)


def _exact_distance(point, forecast, l, alpha):
    """dist(point - c, O ⊕ S_alpha) by brute force: the hull of box vertices plus the capped
    simplex's extreme points (convex hull of the samples when the caps are >= 1)."""
    shape = Polytope(forecast.A, forecast.b)
    w, samples = forecast.weights[l], forecast.samples[l]
    if w.sum() == 0:
        return point_distance(point - forecast.centers[l], shape)
    vertices = _capped_hull_points(w, samples, alpha)
    points = (shape.vertices()[:, None] + vertices[None]).reshape(-1, 3)
    hull = ConvexHull(points)
    K = Polytope(hull.equations[:, :3], -hull.equations[:, 3])
    return point_distance(point - forecast.centers[l], K)


def test_the_bound_of_a_far_neighbour_is_below_the_exact_distance_and_above_its_ball():
    rng = np.random.default_rng(4)
    alpha, theta, d_min = 0.25, 1e-3, 0.3
    for _ in range(40):
        forecast = _forecast(rng, rng.normal(scale=3.0, size=3), warm=rng.random() < 0.2)
        reference = rng.normal(scale=3.0, size=(4, 3))
        split = split_neighbours(
            [forecast], reference, reference[0], np.zeros(4), theta, alpha, d_min, Mode.DRCVAR, 0
        )
        far = split.far  # max_near = 0: it is checked by its bound
        slack = far.slack(reference)
        # The bounding ball of K: the box's circumradius plus the longest weighted sample.
        frame = box_frame(forecast.A, forecast.b)
        longest = np.where(
            forecast.weights > 0, np.linalg.norm(forecast.samples, axis=-1), 0.0
        ).max(axis=1)
        for l in range(4):
            exact = _exact_distance(reference[l], forecast, l, alpha) - far.margin[0, l]
            assert slack[0, l] <= exact + 1e-7
            ball = np.linalg.norm(reference[l] - forecast.centers[l]) - np.linalg.norm(frame.half)
            assert slack[0, l] >= ball - longest[l] - far.margin[0, l] - 1e-12


def test_the_bound_certifies_beside_a_long_shape_where_its_ball_cannot():
    """A 2 x 2 x 100 m prism: 3 m to its side its bound is 2 m less the longest error and the
    margin (its bounding ball has a radius of 50 m); the exact distance confirms it."""
    rng = np.random.default_rng(9)
    shape = box((2.0, 2.0, 100.0), yaw=0.4)
    samples = rng.normal(scale=0.05, size=(1, 5, 3))
    forecast = NeighbourForecast(np.zeros((1, 3)), shape.A, shape.b, samples, np.full((1, 5), 0.2))
    point = 3.0 * yaw_matrix(0.4)[:, 0]  # 3 m along the prism's body x axis, mid-height
    split = split_neighbours(
        [forecast], point[None], point, np.zeros(1), 1e-3, 0.1, 0.3, Mode.DRCVAR, 0
    )
    slack = split.far.slack(point[None])[0, 0]
    longest = np.linalg.norm(samples[0], axis=-1).max()
    np.testing.assert_allclose(slack, 2.0 - longest - 0.3 - 1e-3 / 0.1, atol=1e-12)
    assert slack > 1.0
    assert slack <= _exact_distance(point, forecast, 0, 0.1) - 0.3 - 1e-3 / 0.1 + 1e-7
    # Far by its bound: more than a 1 m reach from it, which its ball could never say.
    assert (
        split_neighbours(
            [forecast], point[None], point, np.ones(1), 1e-3, 0.1, 0.3, Mode.DRCVAR, 1
        ).near
        == []
    )


def test_a_neighbour_left_out_cannot_be_reached_and_the_nearest_are_kept():
    rng = np.random.default_rng(5)
    origin = np.zeros(3)
    reach = 1.0 * np.arange(1, 5)  # 1 m per step
    near_one = _forecast(rng, [2.0, 0, 0])
    far_one = _forecast(rng, [30.0, 0, 0])
    nearer = _forecast(rng, [1.0, 0, 0])
    reference = np.tile(origin, (4, 1))
    split = split_neighbours(
        [near_one, far_one, nearer], reference, origin, reach, 1e-3, 0.1, 0.3, Mode.DRCVAR, 1
    )
    assert split.near == [2]  # the nearest, within the cap of one
    np.testing.assert_array_equal(split.far.index, [0, 1])
    # Whatever plan stays within the reach, the far one's bound keeps it certified.
    plans = origin + reach[:, None] * rng.normal(size=(200, 4, 3)) / np.sqrt(3) / 2
    for plan in plans:
        assert np.all(split.far.slack(plan)[1] > 0)


@pytest.mark.parametrize(
    "kind",
    ["coincident", "collinear", "coplanar", "tiny", "wide", "capped", "unequal", "inside"],
)
def test_the_exact_check_is_sound_and_tight_on_degenerate_samples(kind):
    """The bound n^T r - h_K(n) never exceeds the brute-force distance, and equals it."""
    rng = np.random.default_rng(zlib.crc32(kind.encode()))
    for _ in range(25):
        n_s = 5
        size = rng.uniform(0.3, 2.0, 3)
        shape = box(size, yaw=rng.uniform(-np.pi, np.pi))
        frame = box_frame(shape.A, shape.b)
        spread = {"tiny": 1e-9, "wide": 10.0}.get(kind, 0.3)
        samples = rng.normal(scale=spread, size=(n_s, 3))
        if kind == "coincident":
            samples[:] = samples[0]
        elif kind == "collinear":
            samples = np.outer(rng.normal(size=n_s), rng.normal(size=3))
        elif kind == "coplanar":
            samples[:, 2] = 0.0
        weights = rng.dirichlet(np.ones(n_s)) if kind == "unequal" else np.full(n_s, 1 / n_s)
        alpha = 0.6 if kind == "capped" else 0.15  # alpha N_s > 1: a capped hull
        point = rng.normal(scale=0.2 if kind == "inside" else 3.0, size=3)
        f = NeighbourForecast(np.zeros((1, 3)), shape.A, shape.b, samples[None], weights[None])
        exact = _exact_distance(point, f, 0, alpha)
        found = inflated_distance(point, frame, samples, weights, alpha, np.array([1.0, 0, 0]))
        assert found.solved
        assert found.lower <= exact + 1e-7
        if exact > 1e-6:
            assert found.lower >= exact - 1e-6
        else:
            assert found.lower <= 1e-6  # inside K: never reported as clear


def test_a_failed_projection_leaves_the_guess_bound_and_says_so(monkeypatch):
    from riskmpc.geometry import inflated

    rng = np.random.default_rng(6)
    shape = box((1.0, 1.0, 1.0))
    frame = box_frame(shape.A, shape.b)
    samples, weights = rng.normal(scale=0.2, size=(4, 3)), np.full(4, 0.25)
    guess = np.array([0.0, 1.0, 0.0])
    monkeypatch.setattr(inflated, "_solve_projection", lambda *a: None)
    found = inflated_distance([0.3, 3.0, 0.2], frame, samples, weights, 0.25, guess)
    assert not found.solved
    np.testing.assert_array_equal(found.normal, guess)
    f = NeighbourForecast(np.zeros((1, 3)), shape.A, shape.b, samples[None], weights[None])
    assert found.lower <= _exact_distance(np.array([0.3, 3.0, 0.2]), f, 0, 0.25) + 1e-9


def _far(rng, F, T):
    return FarNeighbours(
        rng.normal(size=(F, T, 3)),
        Rotation.random(F, random_state=1).as_matrix(),
        rng.uniform(0.2, 3.0, (F, 3)),
        rng.uniform(0.1, 0.5, (F, T)),
        rng.uniform(0.3, 0.4, (F, T)),
        np.array([3.0, 4.0])[:F],
    )


def test_a_period_problem_packs_and_unpacks_exactly_and_refuses_another_layout():
    rng = np.random.default_rng(7)
    T = 4
    near = tuple(_forecast(rng, rng.normal(size=3), T=T) for _ in range(3))
    far = _far(rng, 2, T)
    problem = HalfspaceProblem(
        rng.normal(size=12),
        rng.normal(size=12),
        1e-3,
        0.1,
        0.3,
        near,
        rng.normal(size=(T, 3)),
        rng.uniform(0.4, 0.6, 3),
        rng.normal(size=(4, T, 3)),  # four paired neighbours (one near one is an obstacle)
        rng.uniform(0.4, 0.6, (4, 3)),
        np.array([0.0, 2.0, 3.0, 4.0]),
        far,
        np.array([0.0, 2.0, 1.0]),
    )
    back = HalfspaceProblem.unpack(problem.pack(), 12, T)
    for name in ("x0", "goal", "own_plan", "own_half", "near_index"):
        np.testing.assert_array_equal(getattr(back, name), getattr(problem, name))
    for name in ("pair_plans", "pair_halves", "pair_index"):
        np.testing.assert_array_equal(getattr(back, name), getattr(problem, name))
    for a, b in zip(back.neighbours, near, strict=True):
        for field in ("centers", "A", "b", "samples", "weights"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    for field in ("centers", "rotation", "half", "spread", "margin", "index"):
        np.testing.assert_array_equal(getattr(back.far, field), getattr(far, field))
    assert back.theta == 1e-3 and problem.pack()[0] == 6
    # One theta per step (the calibrated radius) packs as layout 7 and comes back per step.
    per_step = dataclasses.replace(problem, theta=np.array([0.0, 0.01, 0.02, 0.05]))
    data = per_step.pack()
    assert data[0] == 7 and data.size == problem.pack().size + T - 1
    np.testing.assert_array_equal(HalfspaceProblem.unpack(data, 12, T).theta, per_step.theta)
    assert HalfspaceProblem.unpack(data, 12, T).alpha == 0.1
    old = problem.pack()
    old[0] = 3
    with pytest.raises(ValueError, match="layout 3; .*run the scenario again to record it anew"):
        HalfspaceProblem.unpack(old, 12, T)
    with pytest.raises(ValueError, match=r"cut short \(\d+ numbers\)"):
        HalfspaceProblem.unpack(problem.pack()[:-5], 12, T)
    longer = np.concatenate([problem.pack(), np.zeros(5)])
    with pytest.raises(ValueError, match="has 5 more numbers than its header says"):
        HalfspaceProblem.unpack(longer, 12, T)
    with pytest.raises(ValueError, match="layout None"):
        HalfspaceProblem.unpack(np.zeros(0), 12, T)
    with pytest.raises(ValueError, match="layout 6; this riskmpc reads layouts"):
        HalfspaceProblem.unpack(problem.pack()[:5], 12, T)  # shorter than its header


@pytest.mark.parametrize("layout", [4, 5])
def test_a_record_of_bounding_balls_replays_with_the_same_bound(layout):
    """Layouts 4 and 5 held each far neighbour's bounding ball (centres, radius, margin, index):
    read as boxes of no extent swept by that radius, their bound is ||z - c|| - rho - margin."""
    rng = np.random.default_rng(10)
    T, F = 4, 2
    far = _far(rng, F, T)
    problem = HalfspaceProblem(
        rng.normal(size=12),
        rng.normal(size=12),
        np.array([0.0, 0.01, 0.02, 0.05]) if layout == 5 else 1e-3,
        0.1,
        0.3,
        (),
        None,
        np.zeros(3),
        np.zeros((0, T, 3)),
        np.zeros((0, 3)),
        np.zeros(0),
        far,
        np.zeros(0),
    )
    radius = rng.uniform(1.0, 2.0, (F, T))
    new = problem.pack()
    head = new[: new.size - (F * T * 3 + F * 9 + F * 3 + 2 * F * T + F)]
    balls = [far.centers.ravel(), radius.ravel(), far.margin.ravel(), far.index]
    old = np.concatenate([head, *balls])
    old[0] = layout
    back = HalfspaceProblem.unpack(old, 12, T).far
    points = rng.normal(scale=3.0, size=(T, 3))
    expected = np.linalg.norm(points[None] - far.centers, axis=-1) - radius - far.margin
    np.testing.assert_allclose(back.slack(points), expected, atol=1e-12)


def test_a_forecast_of_a_box_is_the_box_and_knows_its_frame():
    rng = np.random.default_rng(8)
    for _ in range(10):
        size, yaw = rng.uniform(0.2, 3.0, 3), rng.uniform(-np.pi, np.pi)
        f = NeighbourForecast.of_box(
            np.zeros((2, 3)), size, yaw, np.zeros((2, 1, 3)), np.ones((2, 1))
        )
        shape = box(size, yaw=yaw)
        np.testing.assert_allclose(f.A, shape.A, atol=1e-15)
        np.testing.assert_allclose(f.b, shape.b, atol=1e-15)
        recognised = box_frame(f.A, f.b)
        np.testing.assert_allclose(f.frame.rotation, recognised.rotation, atol=1e-15)
        np.testing.assert_allclose(f.frame.half, recognised.half, atol=1e-15)


def test_the_restored_share_starts_at_nothing_and_reaches_all_by_half_the_horizon():
    share = restored(20)
    assert share[0] == pytest.approx(0.1) and np.all(np.diff(share) >= 0)
    np.testing.assert_array_equal(share[9:], 1.0)


def test_boxes_distance_is_the_closed_form_distance_of_each_box():
    rng = np.random.default_rng(12)
    F = 5
    rotations = Rotation.random(F, random_state=3).as_matrix()
    halves = rng.uniform(0.1, 3.0, (F, 3))
    offsets = rng.normal(scale=3.0, size=(F, 4, 2, 3))
    found = boxes_distance(offsets, rotations, halves)
    assert found.shape == (F, 4, 2)
    for f in range(F):
        expected = box_point_distance(offsets[f].reshape(-1, 3), 2 * halves[f], np.zeros(3),
                                      rotations[f]).reshape(4, 2)  # fmt: skip
        np.testing.assert_allclose(found[f], expected, atol=1e-12)
    assert boxes_distance(np.zeros((0, 4, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3))).shape == (
        0,
        4,
    )


def test_a_neighbour_is_far_exactly_when_its_bound_less_the_reach_stays_above_the_margin():
    """A 1 m cube away from the origin with errors up to 0.2 m, margin d_min + theta / alpha
    = 0.5 m and a reach of up to 0.3 m: far 1 cm beyond face + spread + margin + reach, near 1 cm
    inside it. Near ones come nearest first by the bound along the reference, margin included:
    a neighbour without samples yet (margin d_min) 0.1 m nearer than one with them comes second."""
    T, theta, alpha, d_min = 3, 0.02, 0.1, 0.3
    shape, centre = box((1.0, 1.0, 1.0)), np.array([4.0, -3.0, 2.0])
    samples = np.zeros((T, 4, 3))
    samples[:, 0] = [0.0, 0.0, 0.2]
    forecast = NeighbourForecast(
        np.tile(centre, (T, 1)), shape.A, shape.b, samples, np.full((T, 4), 0.25)
    )
    reach = np.array([0.1, 0.2, 0.3])
    for gap, far in ((0.01, True), (-0.01, False)):
        origin = centre + [0.5 + 0.2 + 0.5 + 0.3 + gap, 0.0, 0.0]
        split = split_neighbours(
            [forecast], np.tile(origin, (T, 1)), origin, reach, theta, alpha, d_min, Mode.DRCVAR, 4
        )
        assert (split.near == []) is far

    origin = np.zeros(3)
    warm = NeighbourForecast(
        np.tile([2.5, 0.0, 0.0], (T, 1)), shape.A, shape.b, np.zeros((T, 4, 3)), np.zeros((T, 4))
    )
    learned = NeighbourForecast(
        np.tile([0.0, 2.6, 0.0], (T, 1)),
        shape.A,
        shape.b,
        np.zeros((T, 4, 3)),
        np.full((T, 4), 0.25),
    )
    split = split_neighbours(
        [warm, learned],
        np.tile(origin, (T, 1)),
        origin,
        np.full(T, 5.0),
        theta,
        alpha,
        d_min,
        Mode.DRCVAR,
        4,
    )
    assert split.near == [1, 0]  # bounds 2.1 - 0.5 = 1.6 m and 2.0 - 0.3 = 1.7 m


@pytest.mark.parametrize("mode", [Mode.DRCVAR, Mode.DETERMINISTIC])
def test_offsets_of_several_normal_sets_at_once_are_each_sets_support_by_brute_force(mode):
    """`halfspace_offsets` of normals (S, J, T, 3) (the certificate passes its two sets at
    once): for each set, n^T c_jl + max over the vertices of O_j ⊕ S_alpha,jl of n^T v +
    d_min + theta / alpha (without S and theta when deterministic)."""
    from riskmpc.control.certificate import InflatedForecasts

    rng = np.random.default_rng(5)
    T, alpha, theta, d_min = 4, 0.3, 0.02, 0.3
    forecasts = [_forecast(rng, [2.0 * j, 1.0, 0.0], T=T) for j in range(3)]
    inflated = InflatedForecasts.from_forecasts(forecasts, theta, alpha, d_min, mode, T)
    normals = rng.normal(size=(2, 3, T, 3))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    offsets = inflated.halfspace_offsets(normals)
    assert offsets.shape == (2, 3, T)
    for s, j, l in np.ndindex(2, 3, T):
        f, n = forecasts[j], normals[s, j, l]
        box_vertices = Polytope(f.A, f.b).vertices()
        h = np.max(box_vertices @ n)
        margin = d_min
        if mode is Mode.DRCVAR:
            h += np.max(_capped_hull_points(f.weights[l], f.samples[l], alpha) @ n)
            margin += theta / alpha
        expected = n @ f.centers[l] + h + margin
        assert offsets[s, j, l] == pytest.approx(expected, abs=1e-9)
        np.testing.assert_array_equal(offsets[s], inflated.halfspace_offsets(normals[s]))
