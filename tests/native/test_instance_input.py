"""kdcast.InstanceTree's arguments: bad input is a TypeError / ValueError that names the argument and
the instance; unusual but valid input (lists, other dtypes, views, generators) just works; the build
reports progress and can be cancelled like KdTree's."""
import gc
import re

import numpy as np
import pytest

import kdcast

import geometry

SPHERE = geometry.icosphere(1)
CUBE = geometry.subdivided_cube(1)


@pytest.fixture(scope="module")
def trees():
    return [kdcast.KdTree(*SPHERE), kdcast.KdTree(*CUBE)]


def matrices(n, offset=3.0):
    m = np.stack([np.eye(4)] * n)
    m[:, 0, 3] = np.arange(n) * offset
    return m


def with_entry(m, index, value):
    m = np.array(m, dtype=np.float64)
    m[index] = value
    return m


BAD = [
    # (meshes, instance_mesh, instance_matrix, exception, message)
    (5, [0], matrices(1), TypeError, r"meshes must be a sequence of kdcast.KdTree"),
    (None, [0], matrices(1), TypeError, r"meshes must be a sequence"),
    ("ab", [0], matrices(1), TypeError, r"meshes must be a sequence"),
    ("brute", [0], matrices(1), TypeError, re.escape("meshes[0] must be a kdcast.KdTree, got BruteForce")),
    ("trees", [0.0, 1.0], matrices(2), TypeError, r"instance_mesh must have a integer dtype"),
    ("trees", [[0, 1]], matrices(2), ValueError, re.escape("instance_mesh must have shape (I,), got (1, 2)")),
    ("trees", [0, 2], matrices(2), ValueError, re.escape("instance_mesh[1] is 2, outside [0, 2)")),
    ("trees", [-1, 0], matrices(2), ValueError, re.escape("instance_mesh[0] is -1, outside [0, 2)")),
    ("trees", None, matrices(2), TypeError, r"instance_mesh must be an array, got None"),
    ("trees", [0, 1], None, TypeError, r"instance_matrix must be an array, got None"),
    ("trees", [0, 1], matrices(2)[:, :3, :], ValueError, re.escape("instance_matrix must have shape (I, 4, 4)")),
    ("trees", [0, 1], matrices(2)[0], ValueError, re.escape("instance_matrix must have shape (I, 4, 4)")),
    ("trees", [0, 1], matrices(3), ValueError,
     re.escape("instance_matrix has 3 matrices but there are 2 instances")),
    ("trees", [0, 1], matrices(2).astype(str), TypeError, r"instance_matrix must have a floating-point dtype"),
    ("trees", [0, 1], with_entry(matrices(2), (1, 2, 1), np.nan), ValueError,
     re.escape("instance_matrix[1] has a NaN entry")),
    ("trees", [0, 1], with_entry(matrices(2), (0, 0, 3), np.inf), ValueError,
     re.escape("instance_matrix[0] has an infinite entry")),
    ("trees", [0, 1], with_entry(matrices(2), (1, 3, 3), np.nan), ValueError,
     re.escape("instance_matrix[1] has a NaN entry")),
    ("trees", [0, 1], with_entry(matrices(2), (1, 3, 0), 0.5), ValueError,
     re.escape("instance_matrix[1] is not affine: its last row must be (0, 0, 0, 1), got (0.5, 0, 0, 1)")),
    ("trees", [0, 1], with_entry(matrices(2), (1, 3, 3), 2.0), ValueError,
     re.escape("instance_matrix[1] is not affine")),
    ("trees", [0, 1], with_entry(matrices(2), (1, 2, 2), 0.0), ValueError,
     re.escape("instance_matrix[1] is singular (its 3x3 part has determinant 0)")),
    ("trees", [0, 1], np.zeros((2, 4, 4)) + np.diag([0, 0, 0, 1.0]), ValueError,
     re.escape("instance_matrix[0] is singular")),
    # Columns within 1e-12 of parallel: nearly singular.
    ("trees", [0, 1], with_entry(with_entry(matrices(2), (1, slice(0, 3), 1), (1.0, 1e-12, 0.0)),
                                 (1, slice(0, 3), 0), (1.0, 0.0, 0.0)), ValueError,
     re.escape("instance_matrix[1] is nearly singular")),
    ("trees", [1, 0], with_entry(matrices(2), (1, 1, 3), 5e12), ValueError,
     re.escape("instance_matrix[1] moves mesh 0 beyond +-1e12")),
    ("trees", [1, 0], with_entry(matrices(2), (0, 0, 0), 1e13), ValueError,
     re.escape("instance_matrix[0] moves mesh 1 beyond +-1e12")),
]


@pytest.mark.parametrize("meshes, instance_mesh, instance_matrix, exception, message", BAD)
def test_bad_arguments_raise_a_clear_error(trees, meshes, instance_mesh, instance_matrix, exception, message):
    if meshes == "trees":
        meshes = trees
    elif meshes == "brute":
        meshes = [kdcast.BruteForce(*SPHERE)]
    with pytest.raises(exception, match=message):
        kdcast.InstanceTree(meshes, instance_mesh, instance_matrix)


@pytest.mark.parametrize("kwargs, exception, message", [
    (dict(traversal_cost=-1.0), ValueError, r"traversal_cost"),
    (dict(intersection_cost=float("nan")), ValueError, r"intersection_cost"),
    (dict(empty_bonus=0.0), ValueError, r"empty_bonus"),
    (dict(empty_bonus=1.5), ValueError, r"empty_bonus"),
    (dict(max_depth=-1), ValueError, r"max_depth must be in \[0, 64\]"),
    (dict(max_depth=65), ValueError, r"max_depth"),
    (dict(threads=0), ValueError, r"threads must be >= 1"),
    (dict(threads="2"), TypeError, r"threads must be an int or None"),
    (dict(progress=42), TypeError, r"progress must be a callable"),
])
def test_bad_build_settings(trees, kwargs, exception, message):
    with pytest.raises(exception, match=message):
        kdcast.InstanceTree(trees, [0, 1], matrices(2), **kwargs)


def test_bad_rays_name_the_argument(trees):
    tree = kdcast.InstanceTree(trees, [0, 1], matrices(2))
    with pytest.raises(ValueError, match=re.escape("origins[1] has a NaN coordinate")):
        tree.intersect([[0, 0, -5], [0, np.nan, 0]], [[0, 0, 1], [0, 0, 1]])
    with pytest.raises(ValueError, match=re.escape("directions[0] has zero length")):
        tree.intersect([[0, 0, -5]], [[0, 0, 0]])
    with pytest.raises(ValueError, match=r"origins and directions must have the same number of rows"):
        tree.intersect(np.zeros((2, 3)), np.ones((3, 3)))
    with pytest.raises(TypeError, match=r"occluded\(\) needs t_max"):
        tree.occluded([[0, 0, -5]], [[0, 0, 1]], None)
    with pytest.raises(ValueError, match=re.escape("t_max[0] is NaN")):
        tree.occluded([[0, 0, -5]], [[0, 0, 1]], [np.nan])
    with pytest.raises(ValueError, match=r"threads must be >= 1"):
        tree.intersect([[0, 0, -5]], [[0, 0, 1]], threads=0)


def test_unusual_but_valid_input(trees):
    reference = kdcast.InstanceTree(trees, np.array([0, 1], np.int32), matrices(2))
    o = np.array([[0.0, 0.0, -5.0], [3.5, 0.5, -5.0]], np.float32)
    d = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]], np.float32)
    want = reference.intersect(o, d)
    assert list(want.instance) == [0, 1]
    variants = [
        (tuple(trees), [0, 1], matrices(2).tolist()),                       # lists and a tuple
        ((t for t in trees), np.array([0, 1], np.uint8), matrices(2).astype(np.float32)),  # generator, uint8
        (trees, np.array([0, 5, 1])[::2], np.repeat(matrices(2), 2, axis=0)[::2]),  # strided views
        (trees, np.array([0, 1], np.int64), matrices(2).astype(np.int32)),  # integer matrices
    ]
    for meshes, instance_mesh, instance_matrix in variants:
        got = kdcast.InstanceTree(meshes, instance_mesh, instance_matrix).intersect(o, d)
        for name in ("t", "triangle", "instance", "u", "v"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    read_only = matrices(2)
    read_only.setflags(write=False)
    kdcast.InstanceTree(trees, [0, 1], read_only)


def test_the_tree_keeps_its_meshes_alive():
    tree = kdcast.InstanceTree([kdcast.KdTree(*SPHERE)], [0, 0], matrices(2))
    gc.collect()
    hits = tree.intersect([[0.0, 0.0, -5.0], [3.0, 0.0, -5.0]], [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    assert list(hits.instance) == [0, 1]
    assert len(tree.meshes) == 1 and isinstance(tree.meshes[0], kdcast.KdTree)
    assert tree.meshes[0].stats["triangles"] == len(SPHERE[1])
    np.testing.assert_array_equal(tree.instance_mesh, [0, 0])
    assert "2 instances of 1 meshes" in repr(tree)


def test_defaults_are_kdcast_defaults(trees):
    """The top level's build settings default to KdTree's (one home: kdcast.DEFAULTS)."""
    explicit = kdcast.InstanceTree(trees, [0, 1, 0], matrices(3), **{
        k: kdcast.DEFAULTS[k].default for k in ("traversal_cost", "intersection_cost", "empty_bonus", "max_depth")})
    default = kdcast.InstanceTree(trees, [0, 1, 0], matrices(3))
    for key in ("nodes", "leaves", "references", "sah_cost"):
        assert explicit.stats[key] == default.stats[key]


# ----------------------------------------------------------------------------------------------
# Progress and cancellation, as KdTree's build.

def many_instances(n=400_000):
    rng = np.random.default_rng(0)
    m = np.stack([np.eye(4)] * n)
    m[:, :3, 3] = rng.uniform(-500, 500, (n, 3))
    return [kdcast.KdTree(*geometry.icosphere(0))], np.zeros(n, np.int32), m


def test_progress_is_reported_in_order_and_ends_at_one():
    meshes, instance_mesh, m = many_instances()
    seen = []
    tree = kdcast.InstanceTree(meshes, instance_mesh, m, progress=lambda f: seen.append(f) or True)
    assert seen and seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen) and all(a <= b for a, b in zip(seen, seen[1:]))
    plain = kdcast.InstanceTree(meshes, instance_mesh, m)
    for key in ("nodes", "leaves", "references", "min_depth", "max_depth", "sah_cost"):
        assert tree.stats[key] == plain.stats[key], key
    seen.clear()
    tree.update(m[::-1].copy(), progress=lambda f: seen.append(f) or True)
    assert seen and seen[-1] == 1.0


def test_returning_false_cancels_the_build_and_the_update():
    meshes, instance_mesh, m = many_instances()
    calls = []

    def stop(fraction):
        calls.append(fraction)
        return False

    with pytest.raises(kdcast.Cancelled, match="cancelled"):
        kdcast.InstanceTree(meshes, instance_mesh, m, progress=stop)
    assert len(calls) == 1
    tree = kdcast.InstanceTree(meshes, instance_mesh, m)
    before = tree.boxes()
    moved = m.copy()
    moved[:, :3, 3] *= 2.0
    with pytest.raises(kdcast.Cancelled, match="update cancelled"):
        tree.update(moved, progress=stop)
    for a, b in zip(before, tree.boxes()):
        np.testing.assert_array_equal(a, b)  # a cancelled update leaves the tree as it was
    np.testing.assert_array_equal(tree.instance_matrix, m)


def test_an_exception_in_the_callback_propagates():
    meshes, instance_mesh, m = many_instances()

    def broken(fraction):
        raise RuntimeError("callback failed")

    with pytest.raises(RuntimeError, match="callback failed"):
        kdcast.InstanceTree(meshes, instance_mesh, m, progress=broken)


def test_tiny_build_still_reports_completion(trees):
    seen = []
    kdcast.InstanceTree(trees, [0], matrices(1), progress=lambda f: seen.append(f) or True)
    assert seen == [1.0]
    kdcast.InstanceTree([], [], [], progress=lambda f: seen.append(f) or True)
    assert seen[-1] == 1.0
