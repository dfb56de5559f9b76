"""The leaf_size knob: nodes with at most leaf_size triangles become leaves without a sweep.

leaf_size=0 (the default) must leave every tree exactly as the SAH alone built it before the knob
existed; with leaf_size=k no interior node holds k or fewer triangles, and queries still give
the linear list's answers.
"""
import hashlib
import os

import numpy as np
import pytest

import kdcast

import geometry
from test_sweep_steps import REPO_ROOT
from test_tree_invariants import tree_structure


def tree_digest(tree):
    """SHA-256 of the boxes, depths and leaf contents, in boxes() order."""
    h = hashlib.sha256()
    lower, upper, depth = tree.boxes()
    for a in (lower, upper, depth):
        h.update(np.ascontiguousarray(a).tobytes())
    for tris in tree.leaf_triangles():
        h.update(b"|" if tris is None else np.ascontiguousarray(tris).tobytes() + b";")
    return h.hexdigest()


def subtree_triangles(tree):
    """Per node in boxes() order: the distinct triangles of the leaves below it (a lower bound
    on the node's own reference count: clipping only ever drops references)."""
    _, _, _, _, children = tree_structure(tree)
    leaves = tree.leaf_triangles()
    sets = [None] * len(leaves)
    for i in reversed(range(len(leaves))):
        if leaves[i] is not None:
            sets[i] = set(np.asarray(leaves[i]).tolist())
        else:
            sets[i] = set().union(*(sets[c] for c in children[i]))
    return sets


# goal_scene(10000) as the SAH alone builds it: 36,353 nodes before leaf_size existed, and
# 36,977 since the root voxel is the scene's box grown by a sliver (sweep_builder.cpp, root_voxel),
# which lets the SAH cut off the empty space above the floor.
GOAL_10K_NODES = 36977


def test_default_leaf_size_builds_the_same_tree_as_before():
    mesh = geometry.goal_scene(10000)
    default, explicit = kdcast.KdTree(*mesh), kdcast.KdTree(*mesh, leaf_size=0)
    assert default.stats["nodes"] == GOAL_10K_NODES
    assert tree_digest(default) == tree_digest(explicit)
    for key in ("nodes", "leaves", "references", "sah_cost", "min_depth", "max_depth"):
        assert default.stats[key] == explicit.stats[key], key


@pytest.mark.parametrize("leaf_size", [1, 2, 4, 16])
@pytest.mark.parametrize("clip", [True, False])
def test_no_interior_node_is_small(leaf_size, clip):
    mesh = geometry.goal_scene(3000)
    tree = kdcast.KdTree(*mesh, leaf_size=leaf_size, clip=clip)
    mask = np.asarray(tree.leaf_mask())
    small = [i for i, s in enumerate(subtree_triangles(tree)) if not mask[i] and len(s) <= leaf_size]
    assert not small, f"interior nodes with <= {leaf_size} triangles: {small[:5]}"
    # A larger leaf size can only stop splitting sooner.
    assert tree.stats["nodes"] <= kdcast.KdTree(*mesh, clip=clip).stats["nodes"]


@pytest.mark.parametrize("leaf_size", [1, 3, 8, 100000])
def test_queries_match_brute_force(leaf_size):
    rng = np.random.default_rng(leaf_size)
    mesh = geometry.goal_scene(2000)
    lower, upper = geometry.bounds(mesh)
    tree, brute = kdcast.KdTree(*mesh, leaf_size=leaf_size), kdcast.BruteForce(*mesh)
    o, d = geometry.rays_at_triangles(rng, mesh, 3000, lower, upper)
    a, b = tree.intersect(o, d), brute.intersect(o, d)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(tree.occluded(o, d, 10.0), brute.occluded(o, d, 10.0))
    if leaf_size >= len(mesh[1]):
        assert tree.stats["nodes"] == 1  # the whole mesh is one leaf


def test_leaf_size_with_progress_and_threads_gives_one_tree():
    mesh = geometry.goal_scene(20000)
    one = kdcast.KdTree(*mesh, leaf_size=4, threads=1)
    many = kdcast.KdTree(*mesh, leaf_size=4, threads=4, progress=lambda f: True)
    assert tree_digest(one) == tree_digest(many)


@pytest.mark.parametrize("bad", [-1, 2 ** 31])
def test_bad_leaf_size_is_refused(bad):
    with pytest.raises(ValueError, match="leaf_size"):
        kdcast.KdTree(*geometry.goal_scene(100), leaf_size=bad)


def test_leaf_size_must_be_an_integer():
    with pytest.raises(TypeError):
        kdcast.KdTree(*geometry.goal_scene(100), leaf_size=2.5)


def test_sweep_steps_still_report_every_step():
    steps = kdcast.sweep_steps()
    assert set(steps) == set(kdcast.SWEEP_STEPS)
    file, first, last = steps["terminate"]
    with open(os.path.join(REPO_ROOT, file), encoding="utf-8") as f:
        lines = f.read().splitlines()[first - 1:last]
    assert any("leaf_size" in line for line in lines), "the leaf size check belongs to the terminate step"
