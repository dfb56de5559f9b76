"""Property tests: the kd-tree answers every query exactly as the linear list does, and agrees with
an independent float64 reference within float32 rounding.

KdTree and BruteForce share the watertight triangle test, so their answers must be identical: the
same hit/miss, bit-identical t, and where both report the same triangle, bit-identical u and v.
Only ties may differ (two triangles at exactly the same t): then the tree's triangle must really
be hit at that t, which a one-triangle BruteForce confirms exactly.
"""
import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast

import geometry
import reference

BUILD_PARAMETERS = st.fixed_dictionaries({
    "traversal_cost": st.sampled_from([1.0, 15.0, 80.0]) | st.floats(0.5, 100.0),
    "intersection_cost": st.sampled_from([1.0, 20.0, 100.0]) | st.floats(1.0, 100.0),
    "empty_bonus": st.sampled_from([0.8, 1.0, 0.1]) | st.floats(0.05, 1.0),
    "max_depth": st.sampled_from([None, None, 0, 1, 2, 4, 7]),
    "clip": st.booleans(),
})

KIND_COUNTS = st.fixed_dictionaries({kind: st.integers(0, 40) for kind in geometry.ADVERSARIAL_KINDS})


@st.composite
def scenes(draw, max_rays=160):
    """A random or adversarial soup in a (scaled, offset) box and a ray batch aimed at it."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    counts = draw(KIND_COUNTS)
    duplicates = draw(st.integers(0, 20))
    vertices, triangles = geometry.adversarial_soup(rng, counts, duplicates)
    scale = draw(st.sampled_from([1.0, 1.0, 1e-2, 37.5, 1e3]))
    offset = np.array(draw(st.sampled_from([(0.0, 0.0, 0.0), (-0.5, -0.5, -0.5), (100.0, -3.0, 7.25)]))) * scale

    n = draw(st.integers(1, max_rays))
    kinds = rng.integers(0, 5, size=n)
    o1, d1 = geometry.random_rays(rng, n, (0, 0, 0), (1, 1, 1))
    o2, d2 = geometry.rays_at_triangles(rng, (vertices, triangles), n, (0, 0, 0), (1, 1, 1))
    o3, d3 = geometry.axis_parallel_rays(rng, n)
    o4, d4 = geometry.rays_from_triangles(rng, (vertices, triangles), n)
    # Origins on grid planes (where splits of grid and planar soups lie), general directions.
    o5, d5 = (rng.integers(0, 5, size=(n, 3)) / 4).astype(np.float32), geometry.random_directions(rng, n)
    origins = np.choose(kinds[:, None], [o1, o2, o3, o4, o5])
    directions = np.choose(kinds[:, None], [d1, d2, d3, d4, d5])

    # Same affine map for mesh and rays, so t means the same thing at every scale.
    vertices = (vertices.astype(np.float64) * scale + offset).astype(np.float32)
    origins = (origins.astype(np.float64) * scale + offset).astype(np.float32)
    directions = (directions.astype(np.float64) * scale).astype(np.float32)
    directions[np.all(directions == 0, axis=1)] = (0.0, 0.0, 1.0)
    return vertices, triangles, origins, directions, rng


@st.composite
def intervals(draw, n):
    """t_min / t_max: defaults, scalars, or per-ray arrays (some empty, some zero-width)."""
    choice = draw(st.sampled_from(["default", "scalar", "per_ray"]))
    if choice == "default":
        return 0.0, None
    if choice == "scalar":
        lo = draw(st.sampled_from([0.0, 0.0, 0.1, 0.5]))
        hi = draw(st.sampled_from([np.inf, 1.0, 2.0, 0.5]))
        return lo, hi
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    lo = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, 1.5, n)).astype(np.float32)
    hi = np.where(rng.random(n) < 0.3, np.inf, lo + rng.uniform(0.0, 2.0, n)).astype(np.float32)
    hi = np.where(rng.random(n) < 0.1, lo, hi)  # zero-width interval [t, t]
    return lo, hi


def assert_same_closest_hits(tree_hits, brute_hits, vertices, triangles, origins, directions, t_min, t_max):
    tree_tri, brute_tri = np.asarray(tree_hits.triangle), np.asarray(brute_hits.triangle)
    tree_t, brute_t = np.asarray(tree_hits.t), np.asarray(brute_hits.t)
    assert tree_tri.dtype == np.int32 and tree_t.dtype == np.float32
    assert np.asarray(tree_hits.u).dtype == np.asarray(tree_hits.v).dtype == np.float32
    np.testing.assert_array_equal(tree_tri >= 0, brute_tri >= 0, err_msg="hit/miss differs")
    np.testing.assert_array_equal(tree_t, brute_t, err_msg="t differs")
    assert np.all(np.isinf(tree_t[tree_tri < 0])), "a miss must report t = inf"
    same = tree_tri == brute_tri
    np.testing.assert_array_equal(np.asarray(tree_hits.u)[same & (tree_tri >= 0)],
                                  np.asarray(brute_hits.u)[same & (brute_tri >= 0)])
    np.testing.assert_array_equal(np.asarray(tree_hits.v)[same & (tree_tri >= 0)],
                                  np.asarray(brute_hits.v)[same & (brute_tri >= 0)])
    # Ties: the tree's triangle must itself be hit at exactly this t.
    t_min_b = np.broadcast_to(np.asarray(t_min, dtype=np.float32), tree_t.shape)
    t_max_b = np.broadcast_to(np.asarray(np.inf if t_max is None else t_max, dtype=np.float32), tree_t.shape)
    for i in np.flatnonzero(~same):
        alone = kdcast.BruteForce(vertices, triangles[[tree_tri[i]]])
        h = alone.intersect(origins[i:i + 1], directions[i:i + 1], t_min=t_min_b[i:i + 1], t_max=t_max_b[i:i + 1])
        assert h.triangle[0] == 0 and h.t[0] == tree_t[i], (
            f"ray {i}: tree reports triangle {tree_tri[i]} at t={tree_t[i]}, brute force triangle {brute_tri[i]}; "
            f"alone, triangle {tree_tri[i]} gives t={h.t[0]}")


@given(scene=scenes(), params=BUILD_PARAMETERS, data=st.data())
def test_intersect_matches_brute_force(scene, params, data):
    vertices, triangles, origins, directions, _ = scene
    t_min, t_max = data.draw(intervals(len(origins)))
    tree = kdcast.KdTree(vertices, triangles, **params)
    brute = kdcast.BruteForce(vertices, triangles)
    tree_hits = tree.intersect(origins, directions, t_min=t_min, t_max=t_max)
    brute_hits = brute.intersect(origins, directions, t_min=t_min, t_max=t_max)
    assert_same_closest_hits(tree_hits, brute_hits, vertices, triangles, origins, directions, t_min, t_max)


@given(scene=scenes(), params=BUILD_PARAMETERS, data=st.data())
def test_occluded_matches_brute_force(scene, params, data):
    vertices, triangles, origins, directions, _ = scene
    t_min, t_max = data.draw(intervals(len(origins)))
    if t_max is None:
        t_max = np.inf
    tree = kdcast.KdTree(vertices, triangles, **params)
    brute = kdcast.BruteForce(vertices, triangles)
    tree_occ = np.asarray(tree.occluded(origins, directions, t_max, t_min=t_min))
    brute_occ = np.asarray(brute.occluded(origins, directions, t_max, t_min=t_min))
    assert tree_occ.dtype == np.bool_ and tree_occ.shape == (len(origins),)
    np.testing.assert_array_equal(tree_occ, brute_occ)
    # Any hit in [t_min, t_max] exists exactly when the closest hit in that interval does.
    closest = brute.intersect(origins, directions, t_min=t_min, t_max=t_max)
    np.testing.assert_array_equal(brute_occ, np.asarray(closest.triangle) >= 0)


@given(scene=scenes(max_rays=100), params=BUILD_PARAMETERS, data=st.data())
def test_tree_agrees_with_float64_reference(scene, params, data):
    vertices, triangles, origins, directions, _ = scene
    t_min, t_max = data.draw(intervals(len(origins)))
    tree = kdcast.KdTree(vertices, triangles, **params)
    hits = tree.intersect(origins, directions, t_min=t_min, t_max=t_max)
    ref = reference.Reference(vertices, triangles, origins, directions, t_min, t_max)
    problems = ref.closest_hit_violations(hits.t, hits.triangle, hits.u, hits.v)
    assert not problems, "\n".join(problems[:10])
    occ = tree.occluded(origins, directions, np.inf if t_max is None else t_max, t_min=t_min)
    problems = ref.occluded_violations(occ)
    assert not problems, "\n".join(problems[:10])


@given(seed=st.integers(0, 2**32 - 1), params=BUILD_PARAMETERS)
def test_hit_point_lies_on_ray_and_triangle(seed, params):
    """t and (u, v) describe the same point: O + t D == (1-u-v) P0 + u P1 + v P2."""
    rng = np.random.default_rng(seed)
    vertices, triangles = geometry.random_soup(rng, 60)
    origins, directions = geometry.rays_at_triangles(rng, (vertices, triangles), 200, (0, 0, 0), (1, 1, 1))
    hits = kdcast.KdTree(vertices, triangles, **params).intersect(origins, directions)
    hit = np.asarray(hits.triangle) >= 0
    assert hit.mean() > 0.5  # the rays are aimed at triangles: most must hit something
    corners = geometry.corners_of((vertices, triangles))[np.asarray(hits.triangle)[hit]]
    u = np.asarray(hits.u, dtype=np.float64)[hit, None]
    v = np.asarray(hits.v, dtype=np.float64)[hit, None]
    on_triangle = (1 - u - v) * corners[:, 0] + u * corners[:, 1] + v * corners[:, 2]
    o, d = origins[hit].astype(np.float64), directions[hit].astype(np.float64)
    on_ray = o + np.asarray(hits.t, dtype=np.float64)[hit, None] * d
    # Compared in the two well-conditioned directions, so rays grazing a triangle (whose t is
    # ill-conditioned along the ray) do not count: the barycentric point lies on the ray's line,
    # and the point at t lies in the triangle's plane.
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    off_line = on_triangle - o
    off_line -= np.einsum("nk,nk->n", off_line, unit)[:, None] * unit
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    twice_area = np.linalg.norm(normal, axis=1)
    normal /= twice_area[:, None]
    off_plane = np.einsum("nk,nk->n", on_ray - corners[:, 0], normal)
    # Barycentrics of thin triangles and grazing rays are ill-conditioned: the reference's bound.
    ref = reference.Reference(vertices, triangles, origins[hit], directions[hit])
    bary_tol = ref.pair(np.arange(hit.sum()), np.asarray(hits.triangle)[hit]).bary_tol
    longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    assert np.all(np.linalg.norm(off_line, axis=1) < 2 * bary_tol * longest)
    assert np.abs(off_plane).max() < 1e-5
    # Unless the ray grazes the triangle, both are the same point.
    steep = np.abs(np.einsum("nk,nk->n", unit, normal)) > 1e-2
    np.testing.assert_allclose(on_triangle[steep], on_ray[steep], atol=1e-4)
    assert np.all((u >= 0) & (v >= 0) & (u + v <= 1 + 1e-6))


@pytest.mark.parametrize("max_depth", [0, 1, 3])
def test_small_max_depth_still_answers_correctly(max_depth):
    rng = np.random.default_rng(max_depth)
    mesh = geometry.goal_scene(2000)
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.rays_at_triangles(rng, mesh, 2000, lower, upper)
    tree = kdcast.KdTree(*mesh, max_depth=max_depth)
    assert tree.stats["max_depth"] <= max_depth
    brute = kdcast.BruteForce(*mesh)
    assert_same_closest_hits(tree.intersect(origins, directions), brute.intersect(origins, directions),
                             mesh[0], mesh[1], origins, directions, 0.0, None)


def test_goal_scene_matches_brute_force_and_reference():
    """A larger, realistic scene (dense sphere inside a sparse one) on camera and random rays."""
    rng = np.random.default_rng(7)
    mesh = geometry.goal_scene(5000)
    lower, upper = geometry.bounds(mesh)
    o1, d1 = geometry.camera_rays((0.0, -12.0, 5.0), (0.0, 0.0, 0.8), 48, 32)
    o2, d2 = geometry.random_rays(rng, 1500, lower, upper)
    origins, directions = np.concatenate([o1, o2]), np.concatenate([d1, d2])
    tree = kdcast.KdTree(*mesh)
    hits = tree.intersect(origins, directions)
    assert_same_closest_hits(hits, kdcast.BruteForce(*mesh).intersect(origins, directions),
                             mesh[0], mesh[1], origins, directions, 0.0, None)
    # The float64 reference on every third ray keeps this test at a few seconds.
    some = slice(0, None, 3)
    ref = reference.Reference(*mesh, origins[some], directions[some])
    problems = ref.closest_hit_violations(hits.t[some], hits.triangle[some], hits.u[some], hits.v[some])
    assert not problems, "\n".join(problems[:10])


def test_t_max_exactly_at_a_hit_counts_it():
    """Hits are counted in the closed interval: t_max (or t_min) equal to the hit's t keeps it."""
    mesh = geometry.subdivided_cube(3)
    rng = np.random.default_rng(3)
    origins, directions = geometry.rays_at_triangles(rng, mesh, 500, (-1, -1, -1), (2, 2, 2))
    tree = kdcast.KdTree(*mesh)
    first = tree.intersect(origins, directions)
    hit = np.asarray(first.triangle) >= 0
    t = np.asarray(first.t)
    again = tree.intersect(origins[hit], directions[hit], t_max=t[hit])
    np.testing.assert_array_equal(again.t, t[hit])
    assert np.all(tree.occluded(origins[hit], directions[hit], t[hit]))
    starting_there = tree.intersect(origins[hit], directions[hit], t_min=t[hit], t_max=t[hit])
    np.testing.assert_array_equal(starting_there.t, t[hit])


def test_ray_lying_in_a_split_plane_finds_the_nearest_hit():
    """A ray inside a split plane (origin on it, that direction component +-0) must visit both
    children over its whole length; the nearer hit is in the child visited second."""
    corners = np.array([
        [[0.75, 0.5, 0.75], [0.25, 0.75, 0.75], [0.25, 0.5, 1.0]],
        [[0.5, 0.5, 0.5], [1.0, 0.0, 0.5], [0.0, 0.5, 1.0]],
        [[0.18952538, 0.62904233, 0.34822407], [-0.21919581, 0.95823479, 0.16804478],
         [-0.01987809, 1.04681981, 0.39876425]],
        [[0.5, 0.5, 0.5], [0.5, 0.25, 0.75], [0.0, 0.5, 0.25]],     # has a vertex on the ray, at t = 0.5
        [[0.25, 1.0, 0.25], [0.25, 0.75, 0.75], [0.0, 0.0, 0.25]]])  # crossed by the ray at t = 0.625
    vertices, triangles = geometry.soup(corners)
    origins = np.array([[-0.5, 0.5, 0.25]] * 2, np.float32)
    directions = np.array([[1.0, -0.0, -0.0], [1.0, 0.0, 0.0]], np.float32)
    brute = kdcast.BruteForce(vertices, triangles).intersect(origins, directions)
    assert list(brute.triangle) == [3, 3] and list(brute.t) == [0.5, 0.5]
    for params in ({}, dict(traversal_cost=1.0, intersection_cost=1.0, clip=False),
                   dict(traversal_cost=1.0, intersection_cost=1.0)):
        tree = kdcast.KdTree(vertices, triangles, **params)
        hits = tree.intersect(origins, directions)
        assert list(hits.t) == [0.5, 0.5], f"{params}: {hits.t} (triangles {hits.triangle})"


@pytest.mark.parametrize("t_min", [-0.3, -1.0, -np.inf])
def test_negative_t_min_is_answered_right_or_refused(t_min):
    """A negative t_min asks for hits behind the origin too: either the tree finds them as the
    linear list does, or it refuses the argument with a ValueError naming t_min."""
    rng = np.random.default_rng(0)
    mesh = geometry.random_soup(rng, 300)
    origins, directions = geometry.random_rays(rng, 3000, (0, 0, 0), (1, 1, 1))
    tree, brute = kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)
    try:
        hits = tree.intersect(origins, directions, t_min=t_min)
    except ValueError as e:
        assert "t_min" in str(e)
        return
    assert_same_closest_hits(hits, brute.intersect(origins, directions, t_min=t_min), *mesh, origins, directions,
                             t_min, None)
    np.testing.assert_array_equal(tree.occluded(origins, directions, np.inf, t_min=t_min),
                                  brute.occluded(origins, directions, np.inf, t_min=t_min))


def test_deep_unbalanced_tree_is_traversed_correctly():
    """Triangles at geometrically shrinking sizes and positions (2^-k) make the SAH peel off one
    per level: a tree close to the depth limit, whose traversal stack must hold."""
    k = np.arange(1, 70, dtype=np.float64)
    x0, zero = 2.0 ** -k, np.zeros_like(k)
    corners = np.stack([np.stack([x0, zero, zero], 1), np.stack([1.5 * x0, x0, zero], 1),
                        np.stack([x0, zero, x0], 1)], 1)
    mesh = geometry.soup(corners)
    tree = kdcast.KdTree(*mesh, max_depth=64, traversal_cost=0.5)
    assert tree.stats["max_depth"] >= 40
    rng = np.random.default_rng(0)
    origins, directions = geometry.rays_at_triangles(rng, mesh, 5000, (0, 0, 0), (0.01, 0.01, 0.01))
    assert_same_closest_hits(tree.intersect(origins, directions), kdcast.BruteForce(*mesh).intersect(origins, directions),
                             mesh[0], mesh[1], origins, directions, 0.0, None)
