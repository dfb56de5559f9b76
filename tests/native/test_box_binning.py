"""The binned top-level builder (SweepBuilder::build_binned, box_binning.hpp) against brute force.

InstanceTree builds its top level with it (first build and update() alike). Binning only changes
which planes are tried: every leaf must still hold every box it overlaps, a box must be reachable
at every point of it, and the tree keeps the sweep's layout and stats identities. Hand-made boxes
pin the cases a binned count can get wrong: flat boxes, boxes with faces exactly on the planes
tried, identical boxes, one huge box among many small ones, and coordinates far from the origin.
bins=0 (the exact sweep) is checked the same way, as the twin.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import kdcast
from kdcast._kdcast import _box_tree as box_tree

import instancing
from test_instance_tree import build, instanced_scenes, local_reference

BINS = [32, 0, 2, 7]


def leaves_of(tree):
    lower, upper, depth, leaves, stats = tree
    return [(lower[i], upper[i], ids) for i, ids in enumerate(leaves) if ids is not None]


def check_tree(lo, hi, tree, max_depth=None, samples=4, seed=0):
    """Brute force: in every leaf each box that overlaps its cell's interior; at sampled points of
    every box (corners included) some leaf whose closed cell holds the point references the box;
    no leaf holds a box that misses its closed cell; the sweep's stats identities."""
    node_lo, node_hi, depth, leaves, stats = tree
    leaf = leaves_of(tree)
    usable = np.all(lo <= hi, axis=1)
    assert stats["nodes"] == len(node_lo) == 2 * stats["leaves"] - 1
    assert stats["leaves"] == len(leaf)
    assert stats["references"] == sum(len(ids) for _, _, ids in leaf)
    assert stats["empty_leaves"] == sum(len(ids) == 0 for _, _, ids in leaf)
    leaf_depths = depth[[ids is not None for ids in leaves]]
    assert stats["min_depth"] == leaf_depths.min() and stats["max_depth"] == leaf_depths.max()
    limit = max_depth if max_depth is not None else kdcast.KdTree.default_max_depth(len(lo))
    assert stats["max_depth"] <= limit
    assert np.isfinite(stats["sah_cost"]) and stats["sah_cost"] >= 0
    if not usable.any():
        assert stats["references"] == 0
        return
    assert np.all(node_lo[0] <= lo[usable]) and np.all(hi[usable] <= node_hi[0])
    member = np.zeros((len(leaf), len(lo)), bool)
    for j, (cell_lo, cell_hi, ids) in enumerate(leaf):
        member[j, ids] = True
        assert np.all(usable[ids]), "an empty box got a reference"
        touches = np.all(lo[ids] <= cell_hi, axis=1) & np.all(hi[ids] >= cell_lo, axis=1)
        assert touches.all(), f"leaf {j} holds boxes {ids[~touches]} that miss its cell"
        inside = usable & np.all(lo < cell_hi, axis=1) & np.all(hi > cell_lo, axis=1)
        lost = np.flatnonzero(inside & ~member[j])
        assert not len(lost), f"leaf {j} misses boxes {lost[:10]} overlapping its cell"
    cells_lo = np.array([c for c, _, _ in leaf])
    cells_hi = np.array([c for _, c, _ in leaf])
    rng = np.random.default_rng(seed)
    corners = np.array([[(k >> a) & 1 for a in range(3)] for k in range(8)], bool)
    for i in np.flatnonzero(usable):
        points = np.concatenate([np.where(corners, hi[i], lo[i]),
                                 lo[i] + rng.random((samples, 3)).astype(np.float32) * (hi[i] - lo[i])])
        points = np.clip(points, lo[i], hi[i])
        for x in points:
            holders = np.all(cells_lo <= x, axis=1) & np.all(x <= cells_hi, axis=1)
            assert (holders & member[:, i]).any(), f"box {i} unreachable at {x}"


def boxes_from(centres, sizes):
    centres = np.asarray(centres, np.float32)
    half = np.asarray(sizes, np.float32) / 2
    return (centres - half).astype(np.float32), (centres + half).astype(np.float32)


def random_boxes(rng, n, flat_fraction=0.0, scale=1.0, offset=0.0):
    lo, hi = boxes_from(rng.uniform(-10, 10, (n, 3)) * scale + offset, rng.exponential(0.5, (n, 3)) * scale)
    flat = rng.random((n, 3)) < flat_fraction
    hi[flat] = lo[flat]
    return lo, hi


@pytest.mark.parametrize("bins", BINS)
def test_flat_boxes(bins):
    """Boxes without extent on one axis (a floor of tiles, a wall), some of them lying in the same plane."""
    rng = np.random.default_rng(1)
    lo, hi = random_boxes(rng, 1500, flat_fraction=0.3)
    lo[:400, 2] = hi[:400, 2] = 0.0  # a floor: 400 boxes flat in z = 0
    lo[400:500, 0] = hi[400:500, 0] = lo[:, 0].min()  # flat in the tight-bound plane the binning tries
    check_tree(lo, hi, box_tree(lo, hi, bins))


@pytest.mark.parametrize("bins", BINS)
def test_boxes_with_faces_on_the_planes_tried(bins):
    """Faces exactly at the tight bounds and at the equally spaced planes of the root voxel."""
    rng = np.random.default_rng(2)
    lo, hi = random_boxes(rng, 2000)
    probe = box_tree(lo, hi, 0)
    root_lo, root_hi = probe[0][0], probe[1][0]
    planes = (root_lo.astype(np.float64) + (root_hi - root_lo).astype(np.float64) * np.arange(1, 32)[:, None] / 32)
    planes = planes.astype(np.float32)
    pick = rng.integers(0, len(planes), (2000, 3))
    axis_plane = planes[pick, np.arange(3)]
    which = rng.random((2000, 3))
    lo = np.where(which < 0.3, axis_plane, lo)
    hi = np.where((which > 0.6) & (axis_plane >= lo), axis_plane, hi)
    hi = np.maximum(hi, lo)
    check_tree(lo, hi, box_tree(lo, hi, bins))


@pytest.mark.parametrize("bins", BINS)
def test_identical_boxes(bins):
    lo = np.tile(np.float32([[0, 0, 0]]), (1000, 1))
    hi = np.tile(np.float32([[1, 2, 3]]), (1000, 1))
    lo[500:] = [5, 5, 5]
    hi[500:] = [5, 6, 7]  # 500 identical flat boxes
    tree = box_tree(lo, hi, bins)
    check_tree(lo, hi, tree)
    assert tree[4]["references"] <= 8 * 1000, "max_duplication bounds the growth"


@pytest.mark.parametrize("bins", BINS)
def test_one_huge_box_among_many_small(bins):
    rng = np.random.default_rng(3)
    lo, hi = random_boxes(rng, 3000, scale=0.01)
    lo[0], hi[0] = [-1e4, -1e4, -1e4], [1e4, 1e4, 1e4]
    check_tree(lo, hi, box_tree(lo, hi, bins))


@pytest.mark.parametrize("bins", BINS)
@pytest.mark.parametrize("scale, offset", [(1e-30, 0.0), (1.0, 1e12 - 1e6), (1e10, 0.0), (1e-3, -5e6)])
def test_extreme_coordinates(bins, scale, offset):
    rng = np.random.default_rng(4)
    lo, hi = random_boxes(rng, 800, flat_fraction=0.1, scale=scale, offset=offset)
    check_tree(lo, hi, box_tree(lo, hi, bins))


@pytest.mark.parametrize("bins", BINS)
def test_empty_and_single_boxes(bins):
    lo = np.float32([[1, 1, 1], [0, 0, 0], [2, 2, 2]])
    hi = np.float32([[0, 0, 0], [1, 1, 1], [2, 2, 2]])  # one empty box, one unit box, one point
    check_tree(lo, hi, box_tree(lo, hi, bins))
    none = np.zeros((0, 3), np.float32)
    assert box_tree(none, none, bins)[4]["references"] == 0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([1, 30, 255, 256, 700, 2500]),
       flat=st.sampled_from([0.0, 0.2, 0.9]), bins=st.sampled_from([32, 1, 3, 64]),
       costs=st.sampled_from([(15.0, 20.0, 0.8), (1.0, 200.0, 1.0), (80.0, 1.0, 0.2)]),
       max_depth=st.sampled_from([None, 0, 2, 40]), snap=st.booleans())
def test_random_boxes_against_brute_force(seed, n, flat, bins, costs, max_depth, snap):
    rng = np.random.default_rng(seed)
    lo, hi = random_boxes(rng, n, flat_fraction=flat)
    if snap:  # coordinates on a coarse grid: many shared faces and coincident flat boxes
        lo, hi = np.floor(lo), np.where(rng.random((n, 3)) < 0.5, np.floor(hi), np.ceil(hi))
        hi = np.maximum(lo, hi)
    t, i, e = costs
    tree = box_tree(lo, hi, bins, traversal_cost=t, intersection_cost=i, empty_bonus=e, max_depth=max_depth)
    check_tree(lo, hi, tree, max_depth=max_depth, samples=1, seed=seed)


def same_tree(a, b):
    """Node for node: boxes, depths, leaves' box indices and stats."""
    for x, y in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(x, y)
    assert [None if ids is None else list(ids) for ids in a[3]] == [None if ids is None else list(ids) for ids in b[3]]
    assert a[4] == b[4]


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 15), flat=st.sampled_from([0.0, 0.3, 1.0]),
       snap=st.sampled_from([None, 1.0, 4.0]), signed_zero=st.booleans(),
       costs=st.sampled_from([(15.0, 20.0, 0.8), (1.0, 200.0, 1.0), (80.0, 1.0, 0.2), (15.0, 20.0, 1e-3)]),
       max_depth=st.sampled_from([None, 1, 40]))
def test_small_nodes_get_the_sweeps_tree(seed, n, flat, snap, signed_zero, costs, max_depth):
    """Below 16 boxes a binned build's nodes take small_split_axis, which must find the exact sweep's
    plane (same candidates, counts, costs and tie-breaks): with fewer than 16 boxes in all, the
    binned tree is the sweep's (bins=0), node for node. Snapped coordinates give shared faces,
    coincident flat boxes and duplicates; -0.0 and +0.0 faces must be one plane."""
    rng = np.random.default_rng(seed)
    lo, hi = random_boxes(rng, n, flat_fraction=flat)
    if snap is not None:
        lo, hi = np.floor(lo / snap) * snap, np.ceil(hi / snap) * snap
        lo = np.where(rng.random((n, 3)) < 0.2, hi, lo)  # some flat on the grid
    if signed_zero:
        zero = rng.random((n, 3)) < 0.3
        lo = np.where(zero, np.float32(-0.0), lo)
        hi = np.where(zero & (rng.random((n, 3)) < 0.5), np.float32(0.0), np.maximum(hi, 0.0))
    lo, hi = lo.astype(np.float32), np.maximum(hi, lo).astype(np.float32)
    t, i, e = costs
    kw = dict(traversal_cost=t, intersection_cost=i, empty_bonus=e, max_depth=max_depth)
    binned = box_tree(lo, hi, 32, **kw)
    same_tree(binned, box_tree(lo, hi, 0, **kw))
    check_tree(lo, hi, binned, max_depth=max_depth, samples=1, seed=seed)


def test_binned_tree_is_close_to_the_sweeps_in_sah_cost():
    """Not a bound the algorithm guarantees, a regression guard on a typical layout: 10,000 scattered
    instances' boxes cost at most a few percent more than the exact sweep's tree."""
    rng = np.random.default_rng(5)
    lo, hi = random_boxes(rng, 10000, scale=3.0)
    exact = box_tree(lo, hi, 0)[4]["sah_cost"]
    binned = box_tree(lo, hi, 32)[4]["sah_cost"]
    assert binned <= 1.1 * exact, (binned, exact)


def test_bad_arguments():
    box = np.zeros((2, 3), np.float32)
    with pytest.raises(ValueError, match="lower and upper must be"):
        box_tree(box, np.zeros((3, 3), np.float32), 32)
    with pytest.raises(ValueError, match="bins must be >= 0"):
        box_tree(box, box, -1)


@settings(max_examples=8, deadline=None)
@given(case=instanced_scenes(min_instances=256, max_instances=600, max_rays=120))
def test_many_instances_match_the_flattened_reference(case):
    """Enough instances for the top level's binned nodes (256+): a first build, and update() onto
    these transforms from other ones."""
    trees = [kdcast.KdTree(v, t) for v, t in case["meshes"]]
    elsewhere = instancing.random_scene(case["rng"], case["meshes"], len(case["instance_mesh"]),
                                        ("translation",), 4.0, case["centre"])[1]
    moved = kdcast.InstanceTree(trees, case["instance_mesh"], elsewhere)
    moved.update(case["matrices"])
    reference_hits = local_reference(case)
    for tree in (build(case), moved):
        hits = tree.intersect(case["origins"], case["directions"])
        flat = instancing.flattened_index(case["first"], hits.instance, hits.triangle)
        problems = reference_hits.closest_hit_violations(hits.t, flat, hits.u, hits.v)
        assert not problems, "\n".join(problems[:10])
