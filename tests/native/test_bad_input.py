"""Bad input gives a ValueError/TypeError that names the argument and the first offending row;
unusual but valid input (lists, other dtypes, views, read-only arrays, empty meshes) just works."""
import re

import numpy as np
import pytest

import kdcast

import geometry

ACCELERATORS = [kdcast.KdTree, kdcast.BruteForce]


def cube():
    return geometry.subdivided_cube(1)  # 8 vertices, 12 triangles


def cube_rays(n=6):
    rng = np.random.default_rng(0)
    return geometry.rays_at_triangles(rng, cube(), n, (-1, -1, -1), (2, 2, 2))


def with_row(array, row, value):
    a = np.array(array, dtype=np.float64 if np.asarray(array).dtype.kind == "f" else np.asarray(array).dtype)
    a[row] = value
    return a


# ----------------------------------------------------------------------------------------------
# Mesh arrays.

V, F = cube()
NAN_AT_17 = with_row(np.concatenate([V, V, V]), 17, (0.0, np.nan, 0.0))

BAD_MESHES = [
    # (vertices, triangles, exception, message pattern)
    (V[:, :2], F, ValueError, r"vertices must have shape \(V, 3\), got \(8, 2\)"),
    (V.reshape(-1), F, ValueError, r"vertices must have shape \(V, 3\)"),
    (V[:, :, None], F, ValueError, r"vertices must have shape \(V, 3\)"),
    (V.astype(str), F, TypeError, r"vertices"),
    (V.astype(np.complex64), F, TypeError, r"vertices"),
    (np.array([[None, None, None]] * 8, dtype=object), F, TypeError, r"vertices"),
    (None, F, TypeError, r"vertices"),
    (NAN_AT_17, F, ValueError, re.escape("vertices[17] has a NaN coordinate")),
    (with_row(with_row(V, 5, (np.inf, 0, 0)), 6, (np.nan, 0, 0)), F, ValueError, r"vertices\[5\].*infinite"),
    (with_row(V, 3, (0, 0, -np.inf)), F, ValueError, r"vertices\[3\].*infinite"),
    (with_row(V, 2, (1e39, 0, 0)), F, ValueError, r"vertices\[2\]"),
    (V, F.astype(np.float64), TypeError, r"triangles.*integer"),
    (V, F[:, :2], ValueError, r"triangles must have shape \(F, 3\), got \(12, 2\)"),
    (V, np.concatenate([F, F[:, :1]], axis=1), ValueError, r"triangles must have shape \(F, 3\)"),
    (V, None, TypeError, r"triangles"),
    (V, with_row(F, 3, (0, 9, 1)), ValueError, re.escape("triangles[3] has index 9 outside [0, 8)")),
    (V, with_row(F, 1, (0, 1, -1)), ValueError, re.escape("triangles[1] has index -1 outside [0, 8)")),
    (V, with_row(F.astype(np.int64), 0, (2**40, 0, 1)), ValueError, re.escape("triangles[0] has index 1099511627776")),
    (V, with_row(F.astype(np.uint64), 4, (np.iinfo(np.uint64).max, 0, 1)), ValueError, r"triangles\[4\]"),
    (np.zeros((0, 3)), F, ValueError, re.escape("triangles[0] has index 0 outside [0, 0)")),
]


@pytest.mark.parametrize("accel", ACCELERATORS)
@pytest.mark.parametrize("vertices, triangles, error, message", BAD_MESHES)
def test_bad_mesh_is_rejected_with_a_clear_message(accel, vertices, triangles, error, message):
    with pytest.raises(error, match=message):
        accel(vertices, triangles)


@pytest.mark.parametrize("vertices, triangles, error, message", BAD_MESHES)
def test_sweep_trace_validates_the_mesh_too(vertices, triangles, error, message):
    with pytest.raises(error, match=message):
        kdcast.sweep_trace(vertices, triangles, np.zeros(3), np.ones(3))


@pytest.mark.parametrize("kwargs, message", [
    (dict(threads=0), r"threads"),
    (dict(threads=-2), r"threads"),
    (dict(max_depth=-1), r"max_depth"),
    (dict(traversal_cost=-1.0), r"traversal_cost"),
    (dict(traversal_cost=float("nan")), r"traversal_cost"),
    (dict(intersection_cost=0.0), r"intersection_cost"),
    (dict(empty_bonus=0.0), r"empty_bonus"),
    (dict(empty_bonus=1.5), r"empty_bonus"),
])
def test_bad_build_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        kdcast.KdTree(V, F, **kwargs)


@pytest.mark.parametrize("threads", ["two", 1.5])
def test_threads_of_the_wrong_type(threads):
    with pytest.raises(TypeError):
        kdcast.KdTree(V, F, threads=threads)
    tree = kdcast.KdTree(V, F)
    o, d = cube_rays()
    with pytest.raises(TypeError):
        tree.intersect(o, d, threads=threads)


@pytest.mark.parametrize("lower, upper", [((0, 0, 0), (1, -1, 1)), ((0, np.nan, 0), (1, 1, 1)), ((0, 0), (1, 1))])
def test_sweep_trace_rejects_a_bad_voxel(lower, upper):
    with pytest.raises(ValueError, match="voxel"):
        kdcast.sweep_trace(V, F, np.array(lower, np.float32), np.array(upper, np.float32))


# ----------------------------------------------------------------------------------------------
# Ray arrays.

O, D = cube_rays()
BAD_RAYS = [
    # (origins, directions, extra kwargs, exception, message pattern)
    (with_row(O, 2, (np.nan, 0, 0)), D, {}, ValueError, re.escape("origins[2] has a NaN coordinate")),
    (O, with_row(with_row(D, 4, (0, np.inf, 0)), 5, (np.nan, 0, 0)), {}, ValueError, r"directions\[4\].*infinite"),
    (O, with_row(with_row(D, 2, (0, 0, 0)), 3, (0, 0, 0)), {}, ValueError, re.escape("directions[2] has zero length")),
    (O, with_row(D, 1, (-0.0, 0.0, -0.0)), {}, ValueError, re.escape("directions[1] has zero length")),
    (O[:, :2], D, {}, ValueError, r"origins must have shape \(R, 3\)"),
    (O, D[:, :, None], {}, ValueError, r"directions must have shape \(R, 3\)"),
    (O[:5], D, {}, ValueError, r"origins and directions.*5 and 6"),
    (O.astype(str), D, {}, TypeError, r"origins"),
    (None, D, {}, TypeError, r"origins"),
    (O, D, dict(t_max=np.array([1.0, np.nan, 1, 1, 1, 1])), ValueError, r"t_max\[1\]"),
    (O, D, dict(t_max=np.ones(4)), ValueError, r"t_max.*\(6,\)"),
    (O, D, dict(t_min=float("nan")), ValueError, r"t_min"),
    # Several problems: a coordinate is reported before any bound, a NaN bound before a +inf t_min,
    # whatever the rows' order.
    (with_row(O, 3, (np.inf, 0, 0)), D, dict(t_min=np.array([np.nan, 0, 0, 0, 0, 0])), ValueError,
     re.escape("origins[3] has an infinite coordinate")),
    (O, D, dict(t_min=np.array([np.inf, 0, 0, 0, 0, 0]), t_max=np.array([1.0, 1, 1, np.nan, 1, 1])), ValueError,
     re.escape("t_max[3] is NaN")),
    (O, D, dict(t_min=np.array([0, 0, np.inf, 0, 0, 0])), ValueError, re.escape("t_min[2] is +inf")),
    # Scalar bounds are checked once, not per row (fill_rays): as row 0's, after every coordinate.
    (O, D, dict(t_max=float("nan")), ValueError, re.escape("t_max[0] is NaN")),
    (O, D, dict(t_min=float("inf")), ValueError, re.escape("t_min[0] is +inf")),
    (O, D, dict(t_min=float("inf"), t_max=float("nan")), ValueError, re.escape("t_max[0] is NaN")),
    (with_row(O, 4, (0, np.nan, 0)), D, dict(t_min=float("nan")), ValueError,
     re.escape("origins[4] has a NaN coordinate")),
    (O, D, dict(threads=0), ValueError, r"threads"),
]


@pytest.mark.parametrize("accel", ACCELERATORS)
@pytest.mark.parametrize("origins, directions, kwargs, error, message", BAD_RAYS)
def test_bad_rays_are_rejected_with_a_clear_message(accel, origins, directions, kwargs, error, message):
    a = accel(V, F)
    with pytest.raises(error, match=message):
        a.intersect(origins, directions, **kwargs)
    kwargs = dict(kwargs)
    t_max = kwargs.pop("t_max", np.inf)
    with pytest.raises(error, match=message):
        a.occluded(origins, directions, t_max, **kwargs)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_origin_limit_is_the_same_in_float32_and_float64(dtype):
    # Float32 input is checked in float32: the largest float32 within 1e12 must pass and the next
    # one above must fail, exactly as when the same values come as float64.
    inside = np.float32(1e12)  # rounds down to 999999995904
    outside = np.nextafter(inside, np.float32(np.inf))
    assert float(inside) <= 1e12 < float(outside)
    tree = kdcast.KdTree(V, F)
    d = np.array([[0.0, 0.0, 1.0]], dtype)
    tree.intersect(np.array([[inside, 0, 0]], dtype), d)
    with pytest.raises(ValueError, match=re.escape("origins[0] has a coordinate")):
        tree.intersect(np.array([[0, -outside, 0]], dtype), d)


def test_occluded_needs_t_max():
    with pytest.raises(TypeError):
        kdcast.KdTree(V, F).occluded(O, D)


# ----------------------------------------------------------------------------------------------
# Valid but unusual input.

def reference_answers(accel):
    a = accel(V, F)
    return a.intersect(O, D), a.occluded(O, D, 2.0)


def same_answers(a, origins, directions, t_max=2.0, expected=None):
    hits, occ = expected
    got = a.intersect(origins, directions)
    np.testing.assert_array_equal(got.t, hits.t)
    np.testing.assert_array_equal(got.triangle, hits.triangle)
    np.testing.assert_array_equal(a.occluded(origins, directions, t_max), occ)


def strided(a):
    """The same values as a non-contiguous view into a larger array."""
    big = np.zeros((a.shape[0] * 2, a.shape[1] + 2), dtype=a.dtype)
    big[::2, 1:-1] = a
    view = big[::2, 1:-1]
    assert not view.flags.c_contiguous
    return view


def read_only(a):
    a = np.array(a)
    a.setflags(write=False)
    return a


VARIANTS = {
    "python lists": lambda a: a.tolist(),
    "non-contiguous view": strided,
    "fortran order": np.asfortranarray,
    "reversed twice": lambda a: a[::-1][::-1],
    "read-only": read_only,
    "float64": lambda a: a.astype(np.float64) if a.dtype.kind == "f" else a,
    "big-endian": lambda a: a.astype(a.dtype.newbyteorder(">")),
    "other integer width": lambda a: a.astype(np.uint16) if a.dtype.kind in "iu" else a,
}


@pytest.mark.parametrize("accel", ACCELERATORS)
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_unusual_but_valid_arrays_give_the_same_answers(accel, variant):
    expected = reference_answers(accel)
    make = VARIANTS[variant]
    v_in, f_in, o_in, d_in = make(V), make(F), make(O), make(D)
    before = [np.array(x, copy=True) for x in (v_in, f_in, o_in, d_in)]
    a = accel(v_in, f_in)
    same_answers(a, o_in, d_in, expected=expected)
    for x, b in zip((v_in, f_in, o_in, d_in), before):
        np.testing.assert_array_equal(np.asarray(x), b)  # inputs are never modified


def test_integer_vertices_are_converted():
    scaled = (V * 4).astype(np.int32)
    a = kdcast.KdTree(scaled, F)
    b = kdcast.KdTree(scaled.astype(np.float32), F)
    o, d = O * 4, D * 4
    np.testing.assert_array_equal(a.intersect(o, d).t, b.intersect(o, d).t)


def test_t_max_per_ray_as_a_list():
    tree = kdcast.KdTree(V, F)
    limits = [0.5, 1.0, 2.0, 3.0, 0.0, 10.0]
    np.testing.assert_array_equal(tree.occluded(O, D, limits), tree.occluded(O, D, np.array(limits)))


@pytest.mark.parametrize("accel", ACCELERATORS)
@pytest.mark.parametrize("vertices", [np.zeros((0, 3)), np.ones((5, 3), np.float32)])
def test_empty_mesh_builds_and_every_ray_misses(accel, vertices):
    a = accel(vertices, np.zeros((0, 3), dtype=np.int32))
    assert a.stats["triangles"] == 0
    hits = a.intersect(O, D)
    assert np.all(np.asarray(hits.triangle) == -1) and np.all(np.isinf(hits.t))
    assert not np.any(a.occluded(O, D, np.inf))


def test_empty_tree_has_valid_boxes_and_stats():
    tree = kdcast.KdTree(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32))
    lower, upper, depth = tree.boxes()
    assert len(lower) == len(upper) == len(depth) == tree.stats["nodes"]
    assert tree.stats["references"] == 0


@pytest.mark.parametrize("accel", ACCELERATORS)
def test_zero_rays(accel):
    a = accel(V, F)
    hits = a.intersect(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(hits.t) == len(hits.triangle) == len(hits.u) == len(hits.v) == 0
    assert len(a.occluded(np.zeros((0, 3)), np.zeros((0, 3)), 1.0)) == 0


@pytest.mark.parametrize("accel", ACCELERATORS)
def test_degenerate_triangles_are_accepted_and_never_hit(accel):
    rng = np.random.default_rng(5)
    mesh = geometry.degenerate_soup(rng, 50)
    a = accel(*mesh)
    corners = geometry.corners_of(mesh)
    # Rays straight at the degenerate triangles' corners and midpoints.
    targets = np.concatenate([corners.mean(axis=1), corners[:, 0], corners[:, 2]])
    origins = targets + geometry.random_directions(rng, len(targets)).astype(np.float64)
    hits = a.intersect(origins.astype(np.float32), (targets - origins).astype(np.float32))
    assert np.all(np.asarray(hits.triangle) == -1)
