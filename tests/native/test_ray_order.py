"""ray_order: intersect() and occluded() may trace a batch in a coherent order of their own
(ray_order.hpp: rays sorted by packet class and origin, so that scattered bounce rays share
packets), but every ray must get bit for bit the hit it gets in the given order, which
test_packets.py ties to the single-ray traversal and BruteForce. Each case compares 'given',
'auto' and 'sorted' for exact equality of t, triangle, u and v and of occluded(), with one and
two threads, for every packet kernel this CPU has.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import kdcast

import geometry
from test_packets import bundles

ORDERS = ("given", "auto", "sorted")


@pytest.fixture(scope="module", params=kdcast.simd_levels(), autouse=True)
def simd_level(request):
    before = kdcast.simd_level()
    kdcast.set_simd_level(request.param)
    yield request.param
    kdcast.set_simd_level(before)


def assert_orders_agree(tree, origins, directions, t_max, t_min=0.0):
    origins = np.ascontiguousarray(origins, np.float32)
    directions = np.ascontiguousarray(directions, np.float32)
    want = tree.intersect(origins, directions, t_min=t_min, t_max=t_max, ray_order="given", threads=1)
    blocked = tree.occluded(origins, directions, t_max, t_min=t_min, ray_order="given", threads=1)
    for order in ORDERS:
        for threads in (1, 2):
            got = tree.intersect(origins, directions, t_min=t_min, t_max=t_max, ray_order=order, threads=threads)
            for field in ("triangle", "t", "u", "v"):
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=f"{order} {field}")
            np.testing.assert_array_equal(
                tree.occluded(origins, directions, t_max, t_min=t_min, ray_order=order, threads=threads), blocked,
                err_msg=order)
    return want


def bounce_rays(rng, mesh, n):
    """Rays from points on the mesh in random directions: the batch 'auto' sorts."""
    return geometry.rays_from_triangles(rng, mesh, n)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 2500),
       kind=st.sampled_from(["bounce", "bundles", "mixed", "axis"]), scene=st.sampled_from(["goal", "soup"]))
def test_every_order_gives_the_hits_of_the_given_order(seed, n, kind, scene):
    rng = np.random.default_rng(seed)
    mesh = (geometry.goal_scene(1500) if scene == "goal" else
            geometry.adversarial_soup(rng, {"random": 200, "grid": 100, "planar": 100, "sliver": 50}))
    lower, upper = geometry.bounds(mesh)
    if kind == "bounce":
        o, d = bounce_rays(rng, mesh, n)
    elif kind == "bundles":
        o, d = bundles(rng, max(1, n // 16), lower, upper, 0.02)
    elif kind == "axis":
        o, d = geometry.axis_parallel_rays(rng, n)
    else:  # coherent bundles, scattered rays and axis-parallel ones, shuffled together
        parts = [bundles(rng, max(1, n // 48), lower, upper, 0.05), bounce_rays(rng, mesh, n // 3),
                 geometry.axis_parallel_rays(rng, n // 3)]
        o = np.concatenate([p[0] for p in parts]).astype(np.float32)
        d = np.concatenate([p[1] for p in parts]).astype(np.float32)
        shuffle = rng.permutation(len(o))
        o, d = o[shuffle], d[shuffle]
    t_max = float(np.linalg.norm(np.asarray(upper) - np.asarray(lower))) * rng.uniform(0.05, 2.0)
    assert_orders_agree(kdcast.KdTree(*mesh), o, d, t_max, t_min=float(rng.choice([0.0, 1e-4])))


def test_sorted_bounce_rays_still_match_brute_force():
    rng = np.random.default_rng(3)
    mesh = geometry.teapot_in_stadium(4000)
    o, d = bounce_rays(rng, mesh, 5000)
    tree, brute = kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)
    got = assert_orders_agree(tree, o, d, np.inf, t_min=1e-4)
    want = brute.intersect(o, d, t_min=1e-4)
    for field in ("triangle", "t", "u", "v"):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field))


def test_one_origin_and_directions_with_zero_components_keep_their_hits():
    # One origin for all (the sort keys on direction then); directions with +0 and -0 components,
    # which share no packet, among them.
    rng = np.random.default_rng(5)
    mesh = geometry.goal_scene(2000)
    d = geometry.random_directions(rng, 3000).astype(np.float32)
    d[1::89, 1] = 0.0
    d[2::83, 0] = -0.0
    d[3::79] = (1.0, 0.0, -0.0)  # along an axis
    o = np.tile(np.float32([0.1, -3.0, 1.0]), (len(d), 1))
    assert_orders_agree(kdcast.KdTree(*mesh), o, d, np.inf)
    # Origins in one plane: that axis gives the sort no bits.
    o[:, 2] = 0.5
    o[:, :2] = rng.uniform(-2, 2, (len(o), 2))
    assert_orders_agree(kdcast.KdTree(*mesh), o, d, np.inf)


def test_keys_that_share_a_digit_keep_their_hits():
    # The radix sort skips a digit that every key shares (ray_order.cpp). From one origin the key
    # is the direction's code: the eight diagonals all get the top cell, so their keys differ in
    # the packet class (the upper digit) alone; one diagonal repeated gives equal keys, which keep
    # their given order. Both above the 256 rays where the radix sort starts, and one below.
    rng = np.random.default_rng(13)
    tree = kdcast.KdTree(*geometry.goal_scene(2000))
    diagonals = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
    for n in (600, 100):
        o = np.tile(np.float32([0.1, -3.0, 1.0]), (n, 1))
        assert_orders_agree(tree, o, diagonals[rng.integers(0, 8, n)], np.inf)
        assert_orders_agree(tree, o, np.repeat(diagonals[5:6], n, axis=0), np.inf)
    # Scattered origins, each ray twice (equal keys) among bounds given per ray.
    o, d = bounce_rays(rng, geometry.goal_scene(2000), 700)
    o, d = np.concatenate([o, o]), np.concatenate([d, d])
    assert_orders_agree(tree, o, d, rng.uniform(0.5, 4.0, len(o)), t_min=rng.uniform(0.0, 1e-3, len(o)))


@pytest.mark.parametrize("intersector", ["fast", "float64"])
def test_orders_agree_for_the_other_intersectors(intersector):
    # No packets there: every order traces the rays one by one.
    rng = np.random.default_rng(11)
    mesh = geometry.goal_scene(1000)
    o, d = bounce_rays(rng, mesh, 800)
    tree = kdcast.KdTree(*mesh)
    if intersector == "float64":
        o, d = o.astype(np.float64), d.astype(np.float64)
    want = tree.intersect(o, d, intersector=intersector, ray_order="given")
    for order in ORDERS:
        got = tree.intersect(o, d, intersector=intersector, ray_order=order)
        np.testing.assert_array_equal(got.triangle, want.triangle)
        np.testing.assert_array_equal(got.t, want.t)


def test_brute_force_accepts_every_order():
    rng = np.random.default_rng(2)
    mesh = geometry.goal_scene(300)
    o, d = bounce_rays(rng, mesh, 200)
    brute = kdcast.BruteForce(*mesh)
    want = brute.intersect(o, d, ray_order="given")
    for order in ORDERS:
        np.testing.assert_array_equal(brute.intersect(o, d, ray_order=order).t, want.t)
        np.testing.assert_array_equal(brute.occluded(o, d, 1.0, ray_order=order), brute.occluded(o, d, 1.0))


@pytest.mark.parametrize("bad", ["coherent", "", "GIVEN"])
def test_an_unknown_order_is_refused(bad):
    tree = kdcast.KdTree(*geometry.goal_scene(100))
    o, d = np.zeros((4, 3), np.float32), np.ones((4, 3), np.float32)
    with pytest.raises(ValueError, match="ray_order"):
        tree.intersect(o, d, ray_order=bad)
    with pytest.raises(ValueError, match="ray_order"):
        tree.occluded(o, d, 1.0, ray_order=bad)


def test_counts_do_not_depend_on_the_order():
    # stats=True: each ray's nodes, leaves and tests are its single-ray counts (ray_counts.hpp),
    # whatever packet the order puts it in, so every order returns the same arrays.
    rng = np.random.default_rng(8)
    mesh = geometry.goal_scene(2000)
    lower, upper = geometry.bounds(mesh)
    parts = [bounce_rays(rng, mesh, 2000), bundles(rng, 40, lower, upper, 0.02)]
    o = np.concatenate([p[0] for p in parts]).astype(np.float32)
    d = np.concatenate([p[1] for p in parts]).astype(np.float32)
    tree = kdcast.KdTree(*mesh)
    for query in (lambda order: tree.intersect(o, d, t_max=3.0, stats=True, ray_order=order),
                  lambda order: tree.occluded(o, d, 3.0, stats=True, ray_order=order)):
        _, want = query("given")
        assert np.asarray(want.tests).sum() > 0
        for order in ("auto", "sorted"):
            _, got = query(order)
            for field in ("nodes", "leaves", "tests"):
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=f"{order} {field}")
    # And the counts of rays in packets are those of the same rays traced one per call.
    _, together = tree.intersect(o, d, t_max=3.0, stats=True, ray_order="sorted")
    for i in range(0, len(o), 37):
        _, alone = tree.intersect(o[i:i + 1], d[i:i + 1], t_max=3.0, stats=True)
        assert (together.nodes[i], together.leaves[i], together.tests[i]) == (alone.nodes[0], alone.leaves[0],
                                                                               alone.tests[0])


def camera_bounce_rays(rng, tree, mesh, width, height):
    """Bounce rays from a camera's hits, in the camera's row-major order: random directions in
    the hemisphere of each hit's geometric normal (turned toward the camera), from just before it.
    What an ambient-occlusion pass of a script sends: consecutive rays start near each other."""
    o, d = geometry.camera_rays((9.0, -7.0, 5.0), (0.0, 0.0, 0.5), width, height)
    hits = tree.intersect(o, d)
    hit = hits.triangle >= 0
    v, tri = mesh
    corners = np.asarray(v, np.float64)[np.asarray(tri)[hits.triangle[hit]]]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals *= np.where(np.sum(normals * d[hit], axis=1) > 0, -1.0, 1.0)[:, None]
    bounce = geometry.random_directions(rng, int(hit.sum())).astype(np.float64)
    bounce *= np.where(np.sum(bounce * normals, axis=1) < 0, -1.0, 1.0)[:, None]
    start = o[hit] + d[hit] * (hits.t[hit] * (1.0 - 1e-4))[:, None]
    return np.ascontiguousarray(start, np.float32), np.ascontiguousarray(bounce, np.float32)


def test_auto_sorts_a_local_batch_window_by_window_and_keeps_every_hit():
    # More rays than two of ray_batch.hpp's 8192-ray windows, the last one partial: 'auto' sorts
    # each window on its own (the plan 'windows'), 'sorted' the whole batch; both must give the
    # hits and counts of the given order.
    rng = np.random.default_rng(21)
    mesh = geometry.goal_scene(6000)
    tree = kdcast.KdTree(*mesh)
    o, d = camera_bounce_rays(rng, tree, mesh, 240, 180)
    assert len(o) > 2 * 8192 and len(o) % 8192
    assert tree._trace_plan(o, d) == "windows"
    assert tree._trace_plan(o, d, ray_order="sorted") == "whole"
    assert tree._trace_plan(o, d, ray_order="given") == "given"
    assert_orders_agree(tree, o, d, 4.0, t_min=1e-4)
    _, want = tree.intersect(o, d, t_max=4.0, stats=True, ray_order="given")
    _, got = tree.intersect(o, d, t_max=4.0, stats=True, threads=2)
    for field in ("nodes", "leaves", "tests"):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)


def test_the_plan_follows_the_batch():
    rng = np.random.default_rng(22)
    mesh = geometry.goal_scene(3000)
    tree = kdcast.KdTree(*mesh)
    o, d = camera_bounce_rays(rng, tree, mesh, 128, 96)
    # The same rays shuffled: consecutive rays start anywhere, a window would hold no region.
    shuffle = rng.permutation(len(o))
    assert tree._trace_plan(o[shuffle], d[shuffle]) == "whole"
    # One window's worth or fewer: the whole batch is one window.
    assert tree._trace_plan(o[:8192], d[:8192]) == "whole"
    # Every ray from one point: the sort keys on directions, which windows would split.
    one = np.tile(o[:1], (len(o), 1))
    assert tree._trace_plan(one, d) == "whole"
    # A camera grid fills packets as it comes.
    co, cd = geometry.camera_rays((9.0, -7.0, 5.0), (0.0, 0.0, 0.5), 128, 96)
    assert tree._trace_plan(co, cd) == "given"
    assert_orders_agree(tree, o[shuffle], d[shuffle], 3.0)
