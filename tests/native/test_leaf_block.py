"""The leaf_block knob: the SAH charges K_I per block of leaf_block triangles of a leaf, since the
traversal tests a leaf's triangles several at a time (test_sweep_steps.py checks the costs of
one node by hand and against a recomputation).

leaf_block=1 is Wald & Havran's model and builds the tree kdcast built before the knob; larger
blocks build shallower trees of longer leaves, which must answer every query as the linear
list does.
"""
import numpy as np
import pytest

import kdcast

import geometry
from test_leaf_size import GOAL_10K_NODES, tree_digest


def test_the_default_builds_the_tree_of_that_block():
    default = kdcast.DEFAULTS["leaf_block"].default
    assert default == 4  # chosen by measurement (docs/benchmarks.md, "Trace speed by ray kind")
    mesh = geometry.goal_scene(3000)
    assert tree_digest(kdcast.KdTree(*mesh)) == tree_digest(kdcast.KdTree(*mesh, leaf_block=default))


def test_leaf_block_one_is_the_tree_of_before():
    tree = kdcast.KdTree(*geometry.goal_scene(10000), leaf_block=1)
    assert tree.stats["nodes"] == GOAL_10K_NODES


def test_larger_blocks_build_fewer_nodes_and_longer_leaves():
    mesh = geometry.goal_scene(10000)
    stats = [kdcast.KdTree(*mesh, leaf_block=b).stats for b in (1, 2, 4, 8)]
    nodes = [s["nodes"] for s in stats]
    assert nodes == sorted(nodes, reverse=True) and nodes[0] > 2 * nodes[-1], nodes
    per_leaf = [s["references"] / (s["leaves"] - s["empty_leaves"]) for s in stats]
    assert per_leaf == sorted(per_leaf), per_leaf
    # A block as large as the mesh makes every split dearer than the one leaf the root is.
    assert kdcast.KdTree(*mesh, leaf_block=len(mesh[1])).stats["nodes"] == 1


@pytest.mark.parametrize("leaf_block", [1, 2, 3, 8, 64])
@pytest.mark.parametrize("scene", ["goal", "stadium", "soup"])
def test_queries_match_brute_force(leaf_block, scene):
    rng = np.random.default_rng(leaf_block)
    mesh = {"goal": lambda: geometry.goal_scene(2000), "stadium": lambda: geometry.teapot_in_stadium(2000),
            "soup": lambda: geometry.adversarial_soup(rng, {"random": 300, "sliver": 100, "planar": 100,
                                                            "spanning": 20})}[scene]()
    lower, upper = geometry.bounds(mesh)
    tree, brute = kdcast.KdTree(*mesh, leaf_block=leaf_block), kdcast.BruteForce(*mesh)
    o, d = geometry.rays_at_triangles(rng, mesh, 3000, lower, upper)
    a, b = tree.intersect(o, d), brute.intersect(o, d)
    for field in ("triangle", "t", "u", "v"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    t_max = float(np.linalg.norm(np.asarray(upper) - np.asarray(lower))) * 0.3
    np.testing.assert_array_equal(tree.occluded(o, d, t_max), brute.occluded(o, d, t_max))


def test_leaf_block_with_threads_and_nlogn_gives_one_tree():
    mesh = geometry.goal_scene(20000)
    one = kdcast.KdTree(*mesh, leaf_block=4, threads=1)
    many = kdcast.KdTree(*mesh, leaf_block=4, threads=4, progress=lambda f: True)
    presorted = kdcast.KdTree(*mesh, leaf_block=4, algorithm="nlogn")
    assert tree_digest(one) == tree_digest(many) == tree_digest(presorted)


@pytest.mark.parametrize("bad", [0, -1, 2 ** 31])
def test_bad_leaf_block_is_refused(bad):
    with pytest.raises(ValueError, match="leaf_block"):
        kdcast.KdTree(*geometry.goal_scene(100), leaf_block=bad)


def test_leaf_block_must_be_an_integer():
    with pytest.raises(TypeError):
        kdcast.KdTree(*geometry.goal_scene(100), leaf_block=2.5)
