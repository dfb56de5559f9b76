"""Structural invariants of built trees, read back through tree.boxes() and tree.leaf_triangles().

boxes() lists nodes parents first, depth first (below child, its subtree, then the above child),
so a node's parent is the nearest earlier node one level up.
"""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast

import geometry
from test_kdtree_properties import BUILD_PARAMETERS, KIND_COUNTS


def tree_structure(tree):
    lower, upper, depth = tree.boxes()
    assert lower.dtype == upper.dtype == np.float32 and depth.dtype == np.int32
    assert lower.shape == upper.shape == (len(depth), 3)
    lower, upper, depth = np.asarray(lower, np.float64), np.asarray(upper, np.float64), np.asarray(depth)
    n = len(depth)
    parent = np.full(n, -1)
    stack = []
    for i in range(n):
        while stack and depth[stack[-1]] >= depth[i]:
            stack.pop()
        if stack:
            parent[i] = stack[-1]
            assert depth[i] == depth[stack[-1]] + 1, f"node {i} skips a level"
        else:
            assert i == 0, f"node {i} has no parent but is not the root"
        stack.append(i)
    children = [[] for _ in range(n)]
    for i in range(1, n):
        children[parent[i]].append(i)
    return lower, upper, depth, parent, children


def zero_area(corners):
    # The same exact test the core uses: float32 differences widened, cross product in float64.
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    cx = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    cy = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    cz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    return (cx == 0) & (cy == 0) & (cz == 0)


def triangle_box_overlap(corners, lower, upper):
    """Separating-axis test (Akenine-Möller) for P (triangle, box) pairs: corners (P, 3, 3),
    lower/upper (P, 3). True where the closed triangle and the closed box intersect."""
    centre = 0.5 * (lower + upper)
    half = 0.5 * (upper - lower)
    v = corners - centre[:, None, :]
    edges = [v[:, 1] - v[:, 0], v[:, 2] - v[:, 1], v[:, 0] - v[:, 2]]
    axes = [np.broadcast_to(np.eye(3)[k], v[:, 0].shape) for k in range(3)]
    axes.append(np.cross(edges[0], edges[1]))
    axes += [np.cross(e, np.eye(3)[k]) for e in edges for k in range(3)]
    overlap = np.ones(len(v), dtype=bool)
    for a in axes:
        p = np.einsum("pk,pvk->pv", a, v)
        r = np.einsum("pk,pk->p", half, np.abs(a))
        overlap &= ~((p.min(axis=1) > r) | (p.max(axis=1) < -r))
    return overlap


def check_tree(mesh, tree, max_depth):
    vertices, triangles = mesh
    corners = geometry.corners_of(mesh)
    degenerate = zero_area(corners) if len(corners) else np.zeros(0, dtype=bool)
    lower, upper, depth, parent, children = tree_structure(tree)
    leaf_lists = tree.leaf_triangles()
    stats = tree.stats
    n = len(depth)
    assert len(leaf_lists) == n
    is_leaf = np.array([len(c) == 0 for c in children])
    for i in range(n):
        assert len(children[i]) in (0, 2), f"node {i} has {len(children[i])} children"
        assert (leaf_lists[i] is None or len(leaf_lists[i]) == 0) if not is_leaf[i] else leaf_lists[i] is not None

    # Depth limit, and stats that agree with the structure.
    assert depth[is_leaf].max() <= max_depth
    leaf_sizes = np.array([len(leaf_lists[i]) for i in np.flatnonzero(is_leaf)])
    assert stats["triangles"] == len(triangles)
    assert stats["nodes"] == n
    assert stats["leaves"] == is_leaf.sum()
    assert stats["leaves"] + (n - is_leaf.sum()) == stats["nodes"]
    assert stats["empty_leaves"] == int(np.sum(leaf_sizes == 0))
    assert stats["references"] == int(leaf_sizes.sum())
    assert stats["min_depth"] == depth[is_leaf].min() and stats["max_depth"] == depth[is_leaf].max()
    assert stats["memory_bytes"] >= 8 * stats["nodes"] + 4 * stats["references"]
    assert stats["build_seconds"] >= 0.0

    # The root holds every triangle that can be hit; children split their parent in two along
    # one axis at one plane strictly inside it.
    if (~degenerate).any():
        pts = corners[~degenerate].reshape(-1, 3)
        assert np.all(pts >= lower[0]) and np.all(pts <= upper[0])
    for i in np.flatnonzero(~is_leaf):
        below, above = children[i]
        assert below == i + 1, "the below child is stored right after its parent"
        differs = np.flatnonzero((lower[below] != lower[i]) | (upper[below] != upper[i]))
        assert len(differs) == 1, f"node {below} does not split node {i} along one axis"
        axis = differs[0]
        split = upper[below][axis]
        assert lower[i][axis] < split < upper[i][axis], f"node {i}: split {split} not strictly inside"
        np.testing.assert_array_equal(lower[below], lower[i])
        expected_above_lower = lower[i].copy()
        expected_above_lower[axis] = split
        np.testing.assert_array_equal(lower[above], expected_above_lower)
        np.testing.assert_array_equal(upper[above], upper[i])
        assert depth[below] == depth[above] == depth[i] + 1


def check_leaf_membership(mesh, tree, clip):
    lower, upper, depth, _, children = tree_structure(tree)
    leaf_lists = tree.leaf_triangles()
    corners = geometry.corners_of(mesh)
    if len(corners) == 0:
        return
    degenerate = zero_area(corners)
    leaves = [i for i in range(len(depth)) if not children[i]]
    scale = max(1.0, float(np.abs(corners).max()))
    eps = 1e-5 * scale
    tri_lo, tri_hi = corners.min(axis=1), corners.max(axis=1)
    for leaf in leaves:
        lo, hi = lower[leaf], upper[leaf]
        referenced = np.zeros(len(corners), dtype=bool)
        refs = np.asarray(leaf_lists[leaf], dtype=np.int64)
        assert np.all((refs >= 0) & (refs < len(corners)))
        referenced[refs] = True
        # Must: every triangle with area that reaches into the leaf's interior (box shrunk by eps;
        # a flat box keeps its zero thickness) is referenced.
        shrink = np.minimum(eps, 0.25 * (hi - lo))
        s_lo, s_hi = lo + shrink, hi - shrink
        near = np.flatnonzero(~degenerate & np.all(tri_hi >= s_lo, axis=1) & np.all(tri_lo <= s_hi, axis=1))
        if len(near):
            inside = triangle_box_overlap(corners[near], np.broadcast_to(s_lo, (len(near), 3)),
                                          np.broadcast_to(s_hi, (len(near), 3)))
            missing = near[inside & ~referenced[near]]
            assert len(missing) == 0, f"leaf {leaf} {lo}..{hi} misses overlapping triangles {missing[:10]}"
        # May: a referenced triangle reaches the leaf's box grown by eps (its bounding box does
        # without clipping; the triangle itself does with clipping).
        g_lo, g_hi = lo - eps, hi + eps
        assert np.all(np.all(tri_hi[refs] >= g_lo, axis=1) & np.all(tri_lo[refs] <= g_hi, axis=1)), \
            f"leaf {leaf} references triangles whose bounds are far from it"
        if clip and len(refs):
            touching = triangle_box_overlap(corners[refs], np.broadcast_to(g_lo, (len(refs), 3)),
                                            np.broadcast_to(g_hi, (len(refs), 3)))
            assert touching.all(), f"leaf {leaf} references triangles {refs[~touching][:10]} that do not reach it"


@given(seed=st.integers(0, 2**32 - 1), counts=KIND_COUNTS, duplicates=st.integers(0, 10), params=BUILD_PARAMETERS)
def test_invariants_on_adversarial_soups(seed, counts, duplicates, params):
    rng = np.random.default_rng(seed)
    mesh = geometry.adversarial_soup(rng, counts, duplicates)
    tree = kdcast.KdTree(*mesh, **params)
    limit = params["max_depth"] if params["max_depth"] is not None else kdcast.KdTree.default_max_depth(len(mesh[1]))
    check_tree(mesh, tree, limit)
    check_leaf_membership(mesh, tree, params["clip"])


@pytest.mark.parametrize("clip", [True, False])
@pytest.mark.parametrize("scene", ["goal", "icosphere", "stadium"])
def test_invariants_on_closed_meshes_and_scenes(scene, clip):
    mesh = {"goal": lambda: geometry.goal_scene(3000), "icosphere": lambda: geometry.icosphere(3),
            "stadium": lambda: geometry.teapot_in_stadium(3000)}[scene]()
    tree = kdcast.KdTree(*mesh, clip=clip)
    check_tree(mesh, tree, kdcast.KdTree.default_max_depth(len(mesh[1])))
    check_leaf_membership(mesh, tree, clip)


def test_sah_cost_matches_the_tree():
    """stats["sah_cost"] = sum over nodes of SA(node)/SA(root) * (K_T for interior, K_I * ceil(n / B)
    for leaves of n triangles, B = leaf_block)."""
    mesh = geometry.goal_scene(2000)
    default_block = kdcast.DEFAULTS["leaf_block"].default
    for kt, ki, block in ((15.0, 20.0, 1), (1.0, 80.0, 1), (15.0, 20.0, 3), (15.0, 20.0, default_block)):
        tree = kdcast.KdTree(*mesh, traversal_cost=kt, intersection_cost=ki, leaf_block=block)
        lower, upper, depth, _, children = tree_structure(tree)
        e = upper - lower
        area = 2 * (e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 2] * e[:, 0])
        sizes = np.array([len(x) if x is not None else 0 for x in tree.leaf_triangles()])
        leaf = np.array([not c for c in children])
        expected = np.sum(area / area[0] * np.where(leaf, ki * -(-sizes // block), kt))
        assert tree.stats["sah_cost"] == pytest.approx(expected, rel=1e-4)
        # The same expectation in RayCounts' units: interior nodes, and every triangle a test.
        p = area / area[0]
        assert tree.stats["expected_nodes"] == pytest.approx(np.sum(p[~leaf]), rel=1e-4)
        assert tree.stats["expected_tests"] == pytest.approx(np.sum(p[leaf] * sizes[leaf]), rel=1e-4)
        per_test = kt * tree.stats["expected_nodes"] + ki * tree.stats["expected_tests"]
        if block == 1:
            assert tree.stats["sah_cost"] == pytest.approx(per_test, rel=1e-12)
        else:
            assert tree.stats["sah_cost"] < per_test
        # The tree is worth building: cheaper than one leaf holding everything.
        assert tree.stats["sah_cost"] < ki * -(-len(mesh[1]) // block)


@pytest.mark.parametrize("n", [1, 2, 7, 100, 1000, 12345, 10**6])
def test_default_max_depth_formula(n):
    assert kdcast.KdTree.default_max_depth(n) == math.floor(8 + 1.3 * math.log2(n) + 0.5)


@pytest.mark.parametrize("max_depth", [0, 1, 2, 5])
def test_max_depth_is_respected_on_degenerate_input(max_depth):
    # 200 coincident copies of one triangle: no split can separate them, and the build must end.
    mesh = geometry.as_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0.5]], np.zeros((200, 3), dtype=int) + [0, 1, 2])
    tree = kdcast.KdTree(*mesh, max_depth=max_depth)
    check_tree(mesh, tree, max_depth)
    check_leaf_membership(mesh, tree, True)
    if max_depth == 0:
        assert tree.stats["nodes"] == 1 and tree.stats["references"] == 200


@pytest.mark.parametrize("axis, side", [(2, 0), (2, 1), (0, 0), (1, 1)])
def test_geometry_in_a_face_of_the_scene_box_gets_its_own_thin_leaves(axis, side):
    # A floor (or wall, or ceiling) lying in a face of the scene's bounding box, with a sphere
    # floating beside it. The root voxel is the box grown by a sliver, so the floor's plane is a
    # split candidate strictly inside it, and the SAH cuts the empty space above the floor off:
    # every leaf holding floor triangles is thin across the floor. Without that, the floor's
    # triangles sit in tall leaves that every ray through the empty space above has to test.
    floor = geometry.grid_patch(24, (-6.0, -6.0, 0.0), (12.0, 0.0, 0.0), (0.0, 12.0, 0.0))
    sphere = geometry.uv_sphere(24, 12, 1.0, (0.0, 0.0, 2.0))
    v, t = geometry.combine(floor, sphere)
    v = np.asarray(v, np.float64)
    if side == 1:
        v[:, 2] = 3.0 - v[:, 2]  # the floor becomes a ceiling
    v[:, [2, axis]] = v[:, [axis, 2]]
    tree = kdcast.KdTree(v.astype(np.float32), t)
    lower, upper, _ = (np.asarray(a, np.float64) for a in tree.boxes())
    mesh_lower, mesh_upper = v.min(axis=0), v.max(axis=0)
    assert np.all(lower[0] < mesh_lower) and np.all(upper[0] > mesh_upper)
    n_floor = len(floor[1])
    thickness = []
    for node, tris in enumerate(tree.leaf_triangles()):
        if tris is not None and np.any(np.asarray(tris) < n_floor):
            thickness.append(upper[node, axis] - lower[node, axis])
    assert thickness and max(thickness) < 1e-3 * (mesh_upper[axis] - mesh_lower[axis])
