"""boxes(), leaf_mask() and leaf_triangles() describe the same nodes in the same (pre-)order."""
import numpy as np

import kdcast

import geometry


def test_leaf_mask_matches_leaf_triangles_and_stats():
    rng = np.random.default_rng(3)
    vertices, triangles = geometry.combine(geometry.icosphere(3), geometry.random_soup(rng, 400))
    tree = kdcast.KdTree(vertices, triangles)
    lower, upper, depth = tree.boxes()
    mask = tree.leaf_mask()
    leaves = tree.leaf_triangles()
    assert mask.dtype == np.bool_ and mask.shape == depth.shape
    assert [entry is not None for entry in leaves] == mask.tolist()
    assert int(mask.sum()) == tree.stats["leaves"]
    # Pre-order: an interior node is followed by its first child, one level deeper; a leaf is not.
    assert np.all(depth[1:][~mask[:-1]] == depth[:-1][~mask[:-1]] + 1)
    assert np.all(depth[1:][mask[:-1]] <= depth[:-1][mask[:-1]])
    assert depth[0] == 0 and mask[-1]


def test_single_leaf_tree():
    tree = kdcast.KdTree(*geometry.icosphere(0), max_depth=0)
    assert tree.leaf_mask().tolist() == [True]
    assert len(tree.leaf_triangles()[0]) == 20
