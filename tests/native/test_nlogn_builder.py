"""The O(N log N) builder (algorithm="nlogn": sort once at the root, splice and merge) builds the
identical tree as the O(N log^2 N) one (algorithm="nlog2n", sort at every node), for every input
and every build setting: same nodes in the same order, same boxes (so the same split axes and
positions), same leaves with the same triangles in the same order, same statistics.

Inputs are random and adversarial soups (triangles lying in candidate planes, coincident
duplicates, zero-area and sliver triangles, grids, whole-box spanners, huge and tiny scales and
offsets) over all settings (clip on/off, K_T / K_I / lambda, max_depth, max_duplication, leaf_size, threads),
plus hand-made cases; queries on the nlogn tree are checked against the linear list.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import kdcast

import geometry


def tree_signature(tree):
    stats = dict(tree.stats)
    stats.pop("build_seconds")
    lower, upper, depth = tree.boxes()
    leaves = [None if x is None else np.asarray(x).tolist() for x in tree.leaf_triangles()]
    return {"stats": stats, "lower": np.asarray(lower).tobytes(), "upper": np.asarray(upper).tobytes(),
            "depth": np.asarray(depth).tobytes(), "leaf_mask": np.asarray(tree.leaf_mask()).tobytes(),
            "leaves": leaves}


def assert_identical(mesh, **config):
    """Builds with both algorithms and compares everything; returns the nlogn tree."""
    reference = kdcast.KdTree(*mesh, algorithm="nlog2n", **config)
    tree = kdcast.KdTree(*mesh, algorithm="nlogn", **config)
    a, b = tree_signature(reference), tree_signature(tree)
    for key in ("stats", "leaf_mask", "depth", "lower", "upper", "leaves"):
        assert a[key] == b[key], f"{key} differs between nlog2n and nlogn for {config}"
    return tree


configs = st.fixed_dictionaries({
    "clip": st.booleans(),
    "traversal_cost": st.sampled_from([15.0, 1.0, 4.0, 60.0]),
    "intersection_cost": st.sampled_from([20.0, 1.0, 7.5, 80.0]),
    "empty_bonus": st.sampled_from([0.8, 1.0, 0.5, 0.99]),
    "max_depth": st.sampled_from([None, 0, 1, 3, 12, 40]),
    "max_duplication": st.sampled_from([8.0, 1.0, 1.5, 3.0, float("inf")]),
    "threads": st.sampled_from([1, 2]),
    "leaf_size": st.sampled_from([0, 0, 1, 4, 32]),
})

kind_counts = st.fixed_dictionaries({kind: st.integers(0, 60) for kind in geometry.ADVERSARIAL_KINDS})
placements = st.sampled_from([(1.0, 0.0), (1e-4, 0.0), (1e4, 0.0), (1.0, 1e6), (1e-3, -3e3), (3e5, 1e3)])


@given(seed=st.integers(0, 2**32 - 1), counts=kind_counts, duplicates=st.integers(0, 30),
       placement=placements, config=configs)
def test_identical_tree_on_adversarial_soups(seed, counts, duplicates, placement, config):
    rng = np.random.default_rng(seed)
    mesh = geometry.adversarial_soup(rng, counts, duplicates)
    scale, offset = placement
    mesh = geometry.transformed(mesh, scale=scale, offset=(offset, -offset, 0.5 * offset))
    assert_identical(mesh, **config)


@settings(max_examples=max(10, settings().max_examples // 2))  # the profile's count, halved: bigger inputs
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 3000), config=configs)
def test_identical_tree_on_larger_random_soups(seed, n, config):
    rng = np.random.default_rng(seed)
    mesh = geometry.random_soup(rng, n, size=float(rng.choice([0.01, 0.1, 0.5])))
    assert_identical(mesh, **config)


def axis_aligned_grid(cells):
    """Unit squares (two triangles each) in every grid plane x|y|z = k/cells: every triangle is
    planar in one axis and lies exactly on a candidate plane of the other triangles."""
    parts = []
    for axis in range(3):
        u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
        for k in range(cells + 1):
            origin = np.eye(3)[axis] * (k / cells)
            parts.append(geometry.grid_patch(cells, origin, u, v))
    return geometry.combine(*parts)


HAND_MADE = {
    "empty": (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32)),
    "one triangle": geometry.soup(np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], np.float64)),
    "one degenerate triangle": geometry.soup(np.array([[[0, 0, 0], [1, 1, 1], [2, 2, 2]]], np.float64)),
    "axis-aligned grid": axis_aligned_grid(4),
    "subdivided cube": geometry.subdivided_cube(6),
    "icosphere": geometry.icosphere(3),
    "1000 coincident triangles": geometry.soup(np.tile([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], (1000, 1, 1)).astype(np.float64)),
    "one plane": geometry.grid_patch(20, (0, 0, 0), (1, 0, 0), (0, 1, 0)),
    "goal scene": geometry.goal_scene(5000),
    "teapot in a stadium": geometry.teapot_in_stadium(5000),
}


@pytest.mark.parametrize("name", sorted(HAND_MADE))
@pytest.mark.parametrize("clip", [True, False])
def test_identical_tree_on_hand_made_cases(name, clip):
    assert_identical(HAND_MADE[name], clip=clip)


@pytest.mark.parametrize("threads", [1, 2])
def test_identical_tree_on_a_scene_big_enough_for_parallel_subtrees(threads):
    # Large nodes sweep and splice their axes on spare threads and hand subtrees to workers.
    tree = assert_identical(geometry.goal_scene(60000), threads=threads)
    assert tree.stats["nodes"] > 1000


def test_nlogn_queries_equal_brute_force():
    rng = np.random.default_rng(5)
    mesh = geometry.adversarial_soup(rng, {kind: 150 for kind in geometry.ADVERSARIAL_KINDS}, duplicates=40)
    tree = kdcast.KdTree(*mesh, algorithm="nlogn")
    brute = kdcast.BruteForce(*mesh)
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.random_rays(rng, 4000, lower, upper)
    a, b = tree.intersect(origins, directions), brute.intersect(origins, directions)
    np.testing.assert_array_equal(a.t, b.t)
    hit = np.isfinite(np.asarray(b.t))
    assert hit.any()
    np.testing.assert_array_equal(np.isfinite(np.asarray(a.t)), hit)
    t_max = np.where(hit, np.asarray(b.t) * 0.5, 5.0).astype(np.float32)
    np.testing.assert_array_equal(tree.occluded(origins, directions, t_max), brute.occluded(origins, directions, t_max))


def test_unknown_algorithm_is_refused():
    with pytest.raises(ValueError, match="algorithm must be 'nlog2n' or 'nlogn'"):
        kdcast.KdTree(*HAND_MADE["icosphere"], algorithm="fast")


def test_nlogn_reports_progress_and_can_be_cancelled():
    vertices, triangles = geometry.goal_scene(150_000)
    seen = []
    kdcast.KdTree(vertices, triangles, algorithm="nlogn", progress=lambda f: seen.append(f) or True)
    assert seen and seen[-1] == 1.0
    assert all(a <= b for a, b in zip(seen, seen[1:])), "progress went backwards"
    with pytest.raises(kdcast.Cancelled, match="cancelled"):
        kdcast.KdTree(vertices, triangles, algorithm="nlogn", progress=lambda f: False)
