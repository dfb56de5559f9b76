"""Per-ray traversal counters: intersect / occluded(..., stats=True) return each ray's interior
nodes, leaves and triangle tests (kdcast.RayCounts, native/include/kdcast/ray_counts.hpp).

The tree's counts are checked, ray by ray and exactly, against traversal_model.py, a Python
re-traversal of the tree's own nodes in float32; BruteForce's against what is exact for it (one
leaf, no nodes, every non-degenerate triangle tested, or those up to the first hit). Rays that
share a packet must count what they count alone. Every case runs once per SIMD level
(kdcast.simd_levels()): each level is a separately compiled kernel, and the numbers must not
depend on it.
"""
import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast

import geometry
import traversal_model
from test_packets import bundles


@pytest.fixture(scope="module", params=kdcast.simd_levels(), autouse=True)
def simd_level(request):
    before = kdcast.simd_level()
    kdcast.set_simd_level(request.param)
    yield request.param
    kdcast.set_simd_level(before)


def counts_of(result):
    counts = result[1]
    return np.stack([counts.nodes, counts.leaves, counts.tests]).astype(np.int64)


def tree_counts(tree, origins, directions, t_min=0.0, t_max=np.inf, any_hit=False, threads=None):
    if any_hit:
        return counts_of(tree.occluded(origins, directions, t_max, t_min=t_min, stats=True, threads=threads))
    return counts_of(tree.intersect(origins, directions, t_min=t_min, t_max=t_max, stats=True, threads=threads))


def assert_counts_match_the_model(mesh, origins, directions, t_min=0.0, t_max=np.inf, **tree_args):
    tree = kdcast.KdTree(*mesh, **tree_args)
    for any_hit in (False, True):
        want = traversal_model.model_counts(tree, *mesh, origins, directions, t_min, t_max, any_hit)
        got = tree_counts(tree, origins, directions, t_min, t_max, any_hit)
        bad = np.nonzero((got != want).any(axis=0))[0]
        assert len(bad) == 0, "any_hit={}: ray {}: got {}, model {}".format(
            any_hit, bad[0], got[:, bad[0]], want[:, bad[0]])
    return tree


MESHES = {
    "soup": lambda rng, n: geometry.random_soup(rng, n),
    "grid": lambda rng, n: geometry.grid_soup(rng, n),
    "planar": lambda rng, n: geometry.planar_soup(rng, n),
    "duplicated": lambda rng, n: geometry.duplicated(geometry.random_soup(rng, max(1, n // 3)), rng, 3),
    "slivers": lambda rng, n: geometry.sliver_soup(rng, n),
    "degenerate": lambda rng, n: geometry.combine(geometry.degenerate_soup(rng, n),
                                                  geometry.random_soup(rng, max(1, n // 2))),
}


@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(sorted(MESHES)), n=st.integers(1, 120),
       rays=st.sampled_from(["random", "at_triangles", "from_triangles", "axis_parallel"]),
       t_max=st.sampled_from([np.inf, 0.3, 2.0]), leaf_size=st.sampled_from([0, 6]),
       clip=st.booleans())
def test_counts_equal_a_python_re_traversal_of_the_nodes(seed, kind, n, rays, t_max, leaf_size, clip):
    rng = np.random.default_rng(seed)
    mesh = MESHES[kind](rng, n)
    lower, upper = geometry.bounds(mesh)
    if rays == "random":
        origins, directions = geometry.random_rays(rng, 60, lower, upper)
    elif rays == "at_triangles":
        origins, directions = geometry.rays_at_triangles(rng, mesh, 60, lower, upper)
    elif rays == "from_triangles":
        origins, directions = geometry.rays_from_triangles(rng, mesh, 60)
    else:
        origins, directions = geometry.axis_parallel_rays(rng, 60)
    assert_counts_match_the_model(mesh, origins, directions, t_max=t_max, leaf_size=leaf_size, clip=clip)


@pytest.mark.parametrize("max_depth", [0, 1, None])
def test_shallow_trees_and_long_leaves(max_depth):
    # Depth 0: the root is a leaf of every triangle (the SIMD leaf test's groups, any-hit answers
    # in the middle of a group); depth 1: one plane.
    rng = np.random.default_rng(11)
    mesh = geometry.goal_scene(400)
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.rays_at_triangles(rng, mesh, 200, lower, upper)
    tree = assert_counts_match_the_model(mesh, origins, directions, max_depth=max_depth)
    if max_depth == 0:
        counts = tree.intersect(origins, directions, stats=True)[1]
        entered = np.asarray(counts.leaves) > 0
        assert entered.all()  # rays aimed at triangles enter the root box
        assert (np.asarray(counts.nodes) == 0).all()
        assert (np.asarray(counts.tests) == tree.stats["references"]).all()


def test_packet_rays_count_what_they_count_alone():
    # Coherent bundles share sixteen- and four-ray packets; the same rays one per call take the
    # single-ray path. A ray's counts are its own either way (ray_counts.hpp says why).
    rng = np.random.default_rng(5)
    mesh = geometry.goal_scene(3000)
    lower, upper = geometry.bounds(mesh)
    origins, directions = bundles(rng, 12, lower, upper, spread=0.02)
    camera_o, camera_d = geometry.camera_rays((0, -12, 5), (0, 0, 0.8), 24, 16)
    origins = np.concatenate([origins, camera_o]).astype(np.float32)
    directions = np.concatenate([directions, camera_d]).astype(np.float32)
    tree = kdcast.KdTree(*mesh)
    for any_hit, t_max in ((False, np.inf), (True, np.inf), (True, 6.0)):
        together = tree_counts(tree, origins, directions, t_max=t_max, any_hit=any_hit)
        alone = np.concatenate([tree_counts(tree, origins[i:i + 1], directions[i:i + 1], t_max=t_max,
                                            any_hit=any_hit) for i in range(len(origins))], axis=1)
        np.testing.assert_array_equal(together, alone)
        assert together[0].sum() > 0
    assert_counts_match_the_model(mesh, origins[:200], directions[:200])


def test_counts_do_not_depend_on_threads_or_batching():
    rng = np.random.default_rng(9)
    mesh = geometry.goal_scene(2000)
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.random_rays(rng, 5000, lower, upper)
    tree = kdcast.KdTree(*mesh)
    one = tree_counts(tree, origins, directions, threads=1)
    np.testing.assert_array_equal(one, tree_counts(tree, origins, directions, threads=3))
    halves = np.concatenate([tree_counts(tree, origins[:1237], directions[:1237]),
                             tree_counts(tree, origins[1237:], directions[1237:])], axis=1)
    np.testing.assert_array_equal(one, halves)


def test_counting_returns_the_same_hits():
    rng = np.random.default_rng(2)
    mesh = geometry.goal_scene(2000)
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.rays_at_triangles(rng, mesh, 3000, lower, upper)
    for accel in (kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)):
        for intersector in ("watertight", "fast", "float64"):
            plain = accel.intersect(origins, directions, intersector=intersector)
            counted, _ = accel.intersect(origins, directions, intersector=intersector, stats=True)
            for name in ("t", "triangle", "u", "v"):
                np.testing.assert_array_equal(getattr(plain, name), getattr(counted, name))
            np.testing.assert_array_equal(
                accel.occluded(origins, directions, 5.0, intersector=intersector),
                accel.occluded(origins, directions, 5.0, intersector=intersector, stats=True)[0])


def test_the_fast_test_counts_like_the_watertight_one_on_clear_cases():
    # The same float32 traversal with Moller-Trumbore in the leaves: where both tests agree on
    # every hit (rays aimed at triangle centres, far from any edge), the same nodes, leaves and
    # tests. ('float64' traces double rays: other rounding, other planes' decisions.)
    mesh = geometry.icosphere(2)
    corners = geometry.corners_of(mesh)
    centres = corners.mean(axis=1)
    origins = np.repeat([[0.1, -3.0, 0.2]], len(centres), axis=0).astype(np.float32)
    directions = (centres - origins).astype(np.float32)
    tree = kdcast.KdTree(*mesh)
    want = counts_of(tree.intersect(origins, directions, stats=True))
    got = counts_of(tree.intersect(origins, directions, stats=True, intersector="fast"))
    np.testing.assert_array_equal(got, want)


def test_a_ray_missing_the_root_box_counts_nothing():
    mesh = geometry.subdivided_cube(3)
    tree = kdcast.KdTree(*mesh)
    origins = np.array([[0.5, 0.5, 3.0], [5.0, 5.0, 5.0], [0.5, 0.5, 3.0], [-2.0, 0.5, 0.5]], np.float32)
    directions = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], np.float32)
    for any_hit in (False, True):
        counts = tree_counts(tree, origins, directions, any_hit=any_hit)
        np.testing.assert_array_equal(counts, 0)
    # Also when the box is in the ray's line but outside its [t_min, t_max].
    short = tree_counts(tree, np.array([[0.5, 0.5, 3.0]], np.float32), np.array([[0.0, 0.0, -1.0]], np.float32),
                        t_max=1.0)
    np.testing.assert_array_equal(short, 0)
    # A tree of nothing counts nothing; BruteForce of nothing too.
    empty = (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32))
    for accel in (kdcast.KdTree(*empty), kdcast.BruteForce(*empty)):
        np.testing.assert_array_equal(counts_of(accel.intersect(origins, directions, stats=True)), 0)


def degenerate_mask(mesh):
    """Mesh::classify_shape's zero-area test, in double on the float32 corners."""
    corners = geometry.corners_of(mesh).astype(np.float32).astype(np.float64)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return np.einsum("fk,fk->f", normal, normal) == 0.0


@pytest.mark.parametrize("kind", ["soup", "degenerate"])
def test_brute_force_tests_every_triangle(kind):
    rng = np.random.default_rng(13)
    mesh = MESHES[kind](rng, 80)
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.rays_at_triangles(rng, mesh, 150, lower, upper, margin=2.0)
    brute = kdcast.BruteForce(*mesh)
    tested = int(np.count_nonzero(~degenerate_mask(mesh)))
    assert 0 < tested <= len(mesh[1]) and (kind == "soup") == (tested == len(mesh[1]))
    closest = counts_of(brute.intersect(origins, directions, stats=True))
    np.testing.assert_array_equal(closest[0], 0)
    np.testing.assert_array_equal(closest[1], 1)
    np.testing.assert_array_equal(closest[2], tested)  # tests = triangles, every ray, box or not
    # Any hit: the triangles up to the first one hit, in index order.
    distances = traversal_model.triangle_distances(*mesh, origins, directions)
    hit = np.isfinite(distances)
    order = np.cumsum(~degenerate_mask(mesh))  # tests done up to and including each triangle
    want = np.where(hit.any(axis=1), order[np.argmax(hit, axis=1)], tested)
    anyhit = counts_of(brute.occluded(origins, directions, np.inf, stats=True))
    np.testing.assert_array_equal(anyhit[2], want)
    assert (want < tested).any()  # some rays stopped early


def test_the_result_types():
    mesh = geometry.subdivided_cube(2)
    tree = kdcast.KdTree(*mesh)
    origins = np.array([[0.5, 0.5, 3.0], [0.2, 0.3, -2.0], [9.0, 9.0, 9.0]])
    directions = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    # stats=False (the default) keeps today's return types.
    assert isinstance(tree.intersect(origins, directions), kdcast.Hits)
    assert isinstance(tree.intersect(origins, directions, stats=False), kdcast.Hits)
    assert isinstance(tree.occluded(origins, directions, 10.0), np.ndarray)
    hits, counts = tree.intersect(origins, directions, stats=True)
    assert isinstance(hits, kdcast.Hits) and isinstance(counts, kdcast.RayCounts)
    occluded, occluded_counts = tree.occluded(origins, directions, 10.0, stats=np.bool_(True))
    assert occluded.dtype == bool and len(occluded_counts) == 3
    for array in (counts.nodes, counts.leaves, counts.tests):
        assert array.dtype == np.uint32 and array.shape == (3,)
    totals = counts.totals
    assert totals == {"rays": 3, "nodes": int(np.sum(counts.nodes, dtype=np.int64)),
                      "leaves": int(np.sum(counts.leaves, dtype=np.int64)),
                      "tests": int(np.sum(counts.tests, dtype=np.int64))}
    assert all(isinstance(v, int) for v in totals.values())
    assert totals["nodes"] > 0 and counts.nodes[2] == 0
    k_t, k_i = tree.stats["traversal_cost"], tree.stats["intersection_cost"]
    assert (k_t, k_i) == (kdcast.DEFAULTS["traversal_cost"].default, kdcast.DEFAULTS["intersection_cost"].default)
    np.testing.assert_array_equal(counts.cost(k_t, k_i),
                                  k_t * counts.nodes.astype(np.float64) + k_i * counts.tests.astype(np.float64))
    assert "RayCounts of 3 rays" in repr(counts)
    custom = kdcast.KdTree(*mesh, traversal_cost=3.5, intersection_cost=0.8)
    assert (custom.stats["traversal_cost"], custom.stats["intersection_cost"]) == (3.5, 0.8)


@pytest.mark.parametrize("bad", [1, 0, "yes", None, 1.0, [True]])
def test_stats_must_be_a_bool(bad):
    mesh = geometry.subdivided_cube(1)
    origins, directions = np.zeros((1, 3)) + 0.5, np.array([[0.0, 0.0, 1.0]])
    for accel in (kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)):
        with pytest.raises(TypeError, match="stats must be True or False"):
            accel.intersect(origins, directions, stats=bad)
        with pytest.raises(TypeError, match="stats must be True or False"):
            accel.occluded(origins, directions, 1.0, stats=bad)


def test_the_node_layout_describes_the_boxes():
    mesh = geometry.goal_scene(1500)
    tree = kdcast.KdTree(*mesh)
    layout = tree.nodes()
    lower, upper, depth = tree.boxes()
    leaf = tree.leaf_mask()
    n = len(leaf)
    assert set(layout) == {"axis", "split", "below", "above", "triangle_count"}
    assert all(len(a) == n for a in layout.values())
    np.testing.assert_array_equal(layout["axis"] < 0, leaf)
    np.testing.assert_array_equal(np.isnan(layout["split"]), leaf)
    counts = [0 if t is None else len(t) for t in tree.leaf_triangles()]
    np.testing.assert_array_equal(layout["triangle_count"], counts)
    assert np.sum(layout["triangle_count"]) == tree.stats["references"]
    for i in np.nonzero(~leaf)[0]:
        a, s = int(layout["axis"][i]), layout["split"][i]
        b, c = layout["below"][i], layout["above"][i]
        assert b == i + 1 and c > b  # pre-order: below subtree right after the parent
        assert depth[b] == depth[c] == depth[i] + 1
        assert upper[b][a] == s and lower[c][a] == s
        np.testing.assert_array_equal(np.delete(lower[b], a), np.delete(lower[i], a))
