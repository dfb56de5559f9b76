"""Ray packets: KdTree.intersect traces consecutive rays sixteen at a time when they share every
direction sign and the watertight test's axis order, else four at a time, else one by one
(packet_traversal.hpp). A packet must return bit for bit what the single-ray traversal returns,
so every case here compares with BruteForce (the single-ray watertight test on every triangle)
for exact equality of t, triangle, u and v, and of occluded() (any-hit packets) over the same
rays. Every case runs once per packet kernel this CPU has (kdcast.simd_levels(): AVX-512, AVX2,
SSE on x86-64), since each is a separately compiled copy.

Random rays rarely form packets (random directions seldom share an octant and a major axis), so
these tests build rays that do: small bundles around one direction, the way neighbouring
pixels' primary rays look.
"""
import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast

import geometry
from test_render import camera


@pytest.fixture(scope="module", params=kdcast.simd_levels(), autouse=True)
def simd_level(request):
    """Runs the module's tests with each packet kernel in turn (module scope: hypothesis forbids
    function-scoped fixtures)."""
    before = kdcast.simd_level()
    kdcast.set_simd_level(request.param)
    yield request.param
    kdcast.set_simd_level(before)


def assert_same_hits(mesh, origins, directions, t_min=0.0, t_max=None, **tree_args):
    origins = np.ascontiguousarray(origins, np.float32)
    directions = np.ascontiguousarray(directions, np.float32)
    tree = kdcast.KdTree(*mesh, **tree_args)
    got = tree.intersect(origins, directions, t_min=t_min, t_max=t_max)
    want = kdcast.BruteForce(*mesh).intersect(origins, directions, t_min=t_min, t_max=t_max)
    np.testing.assert_array_equal(got.triangle, want.triangle)
    np.testing.assert_array_equal(got.t, want.t)
    np.testing.assert_array_equal(got.u, want.u)
    np.testing.assert_array_equal(got.v, want.v)
    # Any-hit packets: occluded() over the same segments, once up to each ray's hit (exclusive
    # of nothing: the hit itself occludes) and once stopping just short of it.
    t_max = np.inf if t_max is None else t_max
    np.testing.assert_array_equal(tree.occluded(origins, directions, t_max, t_min=t_min),
                                  kdcast.BruteForce(*mesh).occluded(origins, directions, t_max, t_min=t_min))
    short = np.where(np.asarray(got.triangle) >= 0, np.asarray(got.t) * np.float32(0.999), t_max)
    short = np.maximum(short, t_min)
    np.testing.assert_array_equal(tree.occluded(origins, directions, short, t_min=t_min),
                                  kdcast.BruteForce(*mesh).occluded(origins, directions, short, t_min=t_min))
    return got


def bundles(rng, count, lower, upper, spread, group=16):
    """`count` groups of `group` rays: a shared base direction, each ray's own origin in the box and
    a direction perturbed by up to `spread` (small spreads keep the group in one packet)."""
    lower, upper = np.asarray(lower, np.float64), np.asarray(upper, np.float64)
    base = np.repeat(geometry.random_directions(rng, count), group, axis=0)
    directions = base + rng.uniform(-spread, spread, base.shape)
    size = np.maximum(upper - lower, 1e-3)
    origins = rng.uniform(lower - 0.25 * size, upper + 0.25 * size, (group * count, 3))
    return origins, directions


def test_primary_rays_of_a_camera_match_brute_force():
    mesh = geometry.goal_scene(3000)
    origins, directions = geometry.camera_rays((0, -12, 5), (0, 0, 0.8), 64, 48)
    hits = assert_same_hits(mesh, origins, directions)
    assert np.count_nonzero(np.asarray(hits.triangle) >= 0) > len(origins) // 4  # the camera sees the scene


def secondary_rays(mesh, hits, origins, directions, rng):
    """The rays a renderer sends from its camera's hits: shadow rays to a point light and bounce
    rays in random directions around the hit triangle's normal, from just before the hit point."""
    hit = np.asarray(hits.triangle) >= 0
    t = np.asarray(hits.t, np.float64)[hit]
    points = origins[hit].astype(np.float64) + directions[hit].astype(np.float64) * (t * (1 - 1e-4))[:, None]
    v = np.asarray(mesh[0], np.float64)[np.asarray(mesh[1])[np.asarray(hits.triangle)[hit]]]
    normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal *= np.where(np.sum(normal * directions[hit], axis=1) > 0, -1.0, 1.0)[:, None]
    bounce = geometry.random_directions(rng, len(points))
    bounce *= np.where(np.sum(bounce * normal, axis=1) < 0, -1.0, 1.0)[:, None]
    light = np.array([4.0, -6.0, 9.0])
    return points, light - points, bounce


@pytest.mark.parametrize("scene", ["goal", "sphere"])
def test_shadow_and_bounce_rays_from_surface_hits_match_brute_force(scene):
    # Secondary rays start on a surface and end soon; shadow rays toward one light mostly share a
    # packet, bounce rays almost never do (each sixteen fails on its directions' signs or major
    # axes and falls back to fours and single rays).
    rng = np.random.default_rng(7)
    if scene == "goal":
        mesh, eye, target = geometry.goal_scene(4000), (0, -12, 5), (0, 0, 0.8)
    else:
        mesh, eye, target = geometry.uv_sphere(40, 60, 1.0, (0.0, 0.0, 1.0)), (0, -4, 2), (0, 0, 1)
    origins, directions = geometry.camera_rays(eye, target, 48, 40)
    hits = kdcast.KdTree(*mesh).intersect(origins, directions)
    points, to_light, bounce = secondary_rays(mesh, hits, origins, directions, rng)
    assert len(points) > 100
    for leaf_size in (0, 8):
        assert_same_hits(mesh, points, to_light, t_max=1.0, leaf_size=leaf_size)
        for t_max in (0.05, 0.5, np.inf):
            assert_same_hits(mesh, points, bounce, t_max=t_max, leaf_size=leaf_size)


def test_packets_across_octant_boundaries_and_partial_tails():
    # A camera looking straight down the y axis: its rays change sign in x and z across the image,
    # so some groups of four mix octants (traced one by one) and the rest form packets. 37 x 29
    # pixels leave a tail of rays that is not a multiple of four.
    mesh = geometry.teapot_in_stadium(4000)
    lower, upper = geometry.bounds(mesh)
    centre = (np.asarray(lower) + np.asarray(upper)) / 2
    eye = centre - np.array([0.0, 2.0 * float(upper[1] - lower[1]), 0.0])
    origins, directions = geometry.camera_rays(eye, centre, 37, 29, fov_degrees=70.0)
    assert_same_hits(mesh, origins, directions)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300), spread=st.sampled_from([1e-4, 1e-2, 0.3]),
       kind=st.sampled_from(["random", "grid", "planar", "sliver", "duplicated", "adversarial"]),
       group=st.sampled_from([16, 4]))
def test_bundles_on_random_and_adversarial_soups_match_brute_force(seed, n, spread, kind, group):
    # Groups of 16 form full packets; groups of 4 never share a 16-ray packet, so each four takes
    # the four-ray fallback.
    rng = np.random.default_rng(seed)
    if kind == "random":
        mesh = geometry.random_soup(rng, n)
    elif kind == "grid":
        mesh = geometry.grid_soup(rng, n)
    elif kind == "planar":
        mesh = geometry.planar_soup(rng, n)
    elif kind == "sliver":
        mesh = geometry.sliver_soup(rng, n)
    elif kind == "duplicated":
        mesh = geometry.duplicated(geometry.random_soup(rng, max(1, n // 4)), rng, 3)
    else:
        mesh = geometry.adversarial_soup(rng, {"random": n, "planar": n // 2, "sliver": n // 4, "degenerate": 4})
    lower, upper = geometry.bounds(mesh)
    origins, directions = bundles(rng, 64 * 4 // group, lower, upper, spread, group)
    assert_same_hits(mesh, origins, directions)
    assert_same_hits(mesh, origins, directions, clip=False, traversal_cost=1.0)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300), leaf_size=st.sampled_from([3, 8, 9, 17, 64]),
       kind=st.sampled_from(["random", "grid", "planar", "sliver", "duplicated", "adversarial"]))
def test_single_rays_through_long_leaves_match_brute_force(seed, n, leaf_size, kind):
    # Rays that share no packet test a leaf of three or more triangles several at a time (lanes =
    # triangles, packet_kernels.cpp); leaf_size makes such leaves, of lengths around the lane
    # widths (4, 8). Random directions with per-ray intervals, so groups of sixteen and of four
    # rarely form and nearly every ray goes alone.
    rng = np.random.default_rng(seed)
    mesh = {"random": lambda: geometry.random_soup(rng, n), "grid": lambda: geometry.grid_soup(rng, n),
            "planar": lambda: geometry.planar_soup(rng, n), "sliver": lambda: geometry.sliver_soup(rng, n),
            "duplicated": lambda: geometry.duplicated(geometry.random_soup(rng, max(1, n // 4)), rng, 3),
            "adversarial": lambda: geometry.adversarial_soup(
                rng, {"random": n, "planar": n // 2, "sliver": n // 4, "degenerate": 4})}[kind]()
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.random_rays(rng, 200, lower, upper)
    t_max = rng.choice([np.inf, 1.0, 0.25], len(origins))
    assert_same_hits(mesh, origins, directions, t_max=t_max, leaf_size=leaf_size)


def test_single_rays_through_shared_vertices_and_edges_of_long_leaves_never_leak():
    # As below, in an order that forms no packet, with every leaf holding many triangles: the
    # lanes' exact-zero redo must keep the test watertight.
    mesh = geometry.icosphere(3)
    vertices, triangles = mesh
    edges = np.unique(np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]),
                              axis=1), axis=0)
    v = vertices.astype(np.float64)
    targets = np.concatenate([v, (v[edges[:, 0]] + v[edges[:, 1]]) / 2])
    targets = targets[np.random.default_rng(3).permutation(len(targets))]
    for leaf_size in (8, 32):
        hits = assert_same_hits(mesh, np.zeros_like(targets), targets, leaf_size=leaf_size)
        assert np.all(np.asarray(hits.triangle) >= 0)


@given(seed=st.integers(0, 2**32 - 1))
def test_per_lane_intervals_in_one_packet(seed):
    # Packets whose lanes have different [t_min, t_max]: a lane's interval must not leak into its
    # neighbours' (a lane stopped short, one started late, one with an empty interval).
    rng = np.random.default_rng(seed)
    mesh = geometry.random_soup(rng, 200)
    lower, upper = geometry.bounds(mesh)
    origins, directions = bundles(rng, 32, lower, upper, 1e-3)
    t_min = rng.choice([0.0, 0.5, 2.0, -1.0], len(origins))
    t_max = t_min + rng.choice([np.inf, 1.0, 0.25, 0.0], len(origins))
    assert_same_hits(mesh, origins, directions, t_min=t_min, t_max=t_max)


def test_packets_through_shared_vertices_and_edges_never_leak():
    # From the centre of a closed sphere, rays aimed at vertices and edge midpoints; sorted by
    # direction class, neighbours share packets. Each passes exactly through a vertex or an edge,
    # where a test that is not watertight can slip through.
    mesh = geometry.icosphere(3)
    vertices, triangles = mesh
    edges = np.unique(np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]),
                              axis=1), axis=0)
    v = vertices.astype(np.float64)
    targets = np.concatenate([v, (v[edges[:, 0]] + v[edges[:, 1]]) / 2])
    order = np.lexsort((np.argmax(np.abs(targets), axis=1), *np.sign(targets).T))
    targets = targets[order]
    hits = assert_same_hits(mesh, np.zeros_like(targets), targets)
    assert np.all(np.asarray(hits.triangle) >= 0)


def test_rays_missing_the_root_box_beside_rays_that_hit():
    # In every packet two lanes miss the scene's box entirely and two hit the sphere.
    mesh = geometry.icosphere(2)
    origins = np.array([[0.1, 0.1, 5.0], [50.0, 0.1, 5.0], [0.12, 0.1, 5.0], [50.0, 50.0, 5.0]] * 8)
    directions = np.tile([0.001, 0.002, -1.0], (len(origins), 1))
    hits = assert_same_hits(mesh, origins, directions)
    tri = np.asarray(hits.triangle)
    assert np.all(tri[0::4] >= 0) and np.all(tri[1::4] < 0)


def test_rays_missing_the_root_box_at_every_lane_position():
    # One lane of each packet hits, at each of the 16 positions in turn; the rest miss the box.
    mesh = geometry.icosphere(2)
    origins = np.tile([50.0, 50.0, 5.0], (16 * 16, 1))
    origins[np.arange(16) * 17] = [0.1, 0.1, 5.0]
    directions = np.tile([0.001, 0.002, -1.0], (len(origins), 1))
    hits = assert_same_hits(mesh, origins, directions)
    assert np.count_nonzero(np.asarray(hits.triangle) >= 0) == 16


def test_render_matches_brute_force_exactly():
    # The renderer's primary rays go in 4 x 4 pixel packets; the region's odd size leaves partial
    # blocks on two sides, traced ray by ray.
    vertices, triangles = geometry.goal_scene(2000)
    scene = kdcast.Scene(vertices, triangles)
    view_inverse, projection_inverse = camera((0.0, -12.0, 5.0), (0.0, 0.0, 0.8), 67, 45)
    args = (view_inverse, projection_inverse, 67, 45, (5.0, -5.0, 10.0))
    got, _ = kdcast.render(scene, kdcast.KdTree(vertices, triangles), *args, shadows=True)
    want, _ = kdcast.render(scene, kdcast.BruteForce(vertices, triangles), *args, shadows=True)
    np.testing.assert_array_equal(got, want)


def test_simd_levels_can_be_listed_and_chosen():
    levels = kdcast.simd_levels()
    assert levels and kdcast.simd_level() in levels
    with pytest.raises(ValueError, match="unknown SIMD level"):
        kdcast.set_simd_level("mmx")
