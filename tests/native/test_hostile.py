"""Hostile input anywhere in the API: NaN/Inf in every numeric argument (vertices, rays,
t_min/t_max, render matrices, light, materials, collision shapes), out-of-range, negative and
int64/uint64-overflow-sized indices, absurd array sizes, non-contiguous and read-only views,
wrong dtypes and shapes, empty arrays.

The contract: a clear exception (ValueError or TypeError with a message; MemoryError only where the
request really is for terabytes) or a correct result, never a crash or a hang. "Correct" is
checked, not assumed: an accepted call must answer like an equivalent well-formed call, or at
least give self-consistent hits (no NaN, misses at t = inf, hits inside [t_min, t_max]).
test_bad_input.py covers the core's messages for the common mistakes; this file widens the net.

Cases that can crash the interpreter run in a subprocess, so a segfault fails one test instead of
killing the suite.
"""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import kdcast

import geometry
import watchdog

NAN, INF = float("nan"), float("inf")
V, F = geometry.subdivided_cube(1)                      # the unit cube: 8 vertices, 12 triangles
O = np.array([[0.5, 0.5, -1.0], [0.2, 0.3, 2.0], [-1.0, 0.25, 0.75]], np.float32)
D = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]], np.float32)
EYE = np.eye(4)
VIEW = np.eye(4)
VIEW[:3, 3] = (0.5, 0.5, 3.0)
PROJ = np.linalg.inv(np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1.01, -0.2], [0, 0, -1, 0]], float))
LIGHT = (0.2, 0.3, 4.0)
CLEAR = (ValueError, TypeError)


no_hang = watchdog.no_hang(60)


@pytest.fixture(scope="module")
def tree():
    return kdcast.KdTree(V, F)


@pytest.fixture(scope="module")
def scene():
    return kdcast.Scene(V, F)


def clear_or(call, check):
    """Either call raises a ValueError/TypeError with a message, or its result passes check."""
    try:
        result = call()
    except CLEAR as e:
        assert str(e).strip(), "an exception without a message is not a clear one"
        return None
    check(result)
    return result


def assert_sane_hits(hits, triangles=len(F), t_min=0.0, t_max=INF):
    t = np.asarray(hits.t, np.float64)
    tri = np.asarray(hits.triangle)
    assert not np.isnan(t).any(), "NaN t"
    assert np.all((tri >= -1) & (tri < triangles))
    np.testing.assert_array_equal(tri < 0, np.isinf(t))
    hit = tri >= 0
    with np.errstate(over="ignore"):  # bounds beyond float32 become +-inf, as in kdcast
        lo = np.broadcast_to(np.asarray(t_min, np.float32), t.shape)[hit]
        hi = np.broadcast_to(np.asarray(t_max, np.float32), t.shape)[hit]
    assert np.all((t[hit] >= lo) & (t[hit] <= hi))
    u, v = np.asarray(hits.u)[hit], np.asarray(hits.v)[hit]
    assert np.all(np.isfinite(u) & np.isfinite(v))


def same_hits(a, b):
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.triangle, b.triangle)


# ----------------------------------------------------------------------------------------------
# The mesh.

def with_value(array, index, value, dtype=np.float64):
    a = np.array(array, dtype=dtype)
    a[index] = value
    return a


@pytest.mark.parametrize("accel", [kdcast.KdTree, kdcast.BruteForce])
@pytest.mark.parametrize("value", [NAN, INF, -INF, 1e39, -1e300])
@pytest.mark.parametrize("row, column", [(0, 0), (7, 2), (3, 1)])
@pytest.mark.parametrize("dtype", [np.float64, np.longdouble])
def test_non_finite_vertex_anywhere_is_rejected_naming_it(accel, value, row, column, dtype):
    vertices = with_value(V, (row, column), value, dtype)
    with pytest.raises(ValueError, match=rf"vertices\[{row}\]"):
        accel(vertices, F)


@pytest.mark.parametrize("value", [NAN, INF])
def test_non_finite_vertex_in_python_lists(value):
    vertices = V.tolist()
    vertices[5][1] = value
    with pytest.raises(ValueError, match=r"vertices\[5\]"):
        kdcast.KdTree(vertices, F.tolist())


@pytest.mark.parametrize("index", [8, -1, 2**31 - 1, 2**31, 2**32, 2**63 - 1, -2**63])
@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.int8, np.uint32, np.uint64])
def test_out_of_range_indices_of_every_width(index, dtype):
    info = np.iinfo(dtype)
    if not info.min <= index <= info.max:
        pytest.skip(f"{index} does not fit {np.dtype(dtype).name}")
    triangles = np.array(F, dtype=dtype)
    triangles[4, 1] = index
    with pytest.raises(ValueError, match=r"triangles\[4\] has index"):
        kdcast.KdTree(V, triangles)
    with pytest.raises(ValueError, match=r"triangles\[4\] has index"):
        kdcast.BruteForce(V, triangles)


def test_python_integers_beyond_int64():
    with pytest.raises(CLEAR, match="triangles"):
        kdcast.KdTree(V, [[2**70, 0, 1]])
    with pytest.raises(CLEAR, match="triangles"):
        kdcast.KdTree(V, [[-2**70, 0, 1]])


@pytest.mark.parametrize("name, vertices, triangles", [
    ("bool vertices", V.astype(bool), F),
    ("bool triangles", V, F.astype(bool)),
    ("object vertices", V.astype(object), F),
    ("object triangles", V, F.astype(object)),
    ("complex vertices", V.astype(np.complex128), F),
    ("str vertices", V.astype(str), F),
    ("bytes triangles", V, F.astype("S4")),
    ("datetime vertices", V.astype("datetime64[s]"), F) if hasattr(np, "datetime64") else ("", V, F),
    ("structured vertices", np.zeros(8, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")]), F),
    ("float triangles", V, F.astype(np.float32)),
    ("0-d vertices", np.float32(1.0), F),
    ("1-d vertices", V.reshape(-1), F),
    ("4-column vertices", np.zeros((8, 4)), F),
    ("3-d vertices", V[None], F),
    ("(0,) vertices", np.zeros(0), np.zeros((0, 3), int)),
    ("(0, 0) vertices", np.zeros((0, 0)), np.zeros((0, 3), int)),
    ("0-d triangles", V, np.int32(0)),
    ("1-d triangles", V, F.reshape(-1)),
    ("4-column triangles", V, np.zeros((3, 4), int)),
    ("(0,) triangles", V, np.zeros(0, int)),
    ("ragged list", [[0, 0], [1, 1, 1]], F),
    ("dict", {"x": 1}, F),
    ("generator", (x for x in range(3)), F),
])
@pytest.mark.parametrize("accel", [kdcast.KdTree, kdcast.BruteForce])
def test_wrong_dtypes_and_shapes_of_the_mesh(accel, name, vertices, triangles):
    if not name:
        pytest.skip("numpy without datetime64")
    # Nothing here is a valid mesh, except perhaps bool/float16-like conversions: those must then
    # build the same tree as the plain arrays.
    result = clear_or(lambda: accel(vertices, triangles), lambda a: None)
    if result is not None:
        plain = accel(np.asarray(vertices, np.float32), np.asarray(triangles).astype(np.int64))
        same_hits(result.intersect(O, D), plain.intersect(O, D))


@pytest.mark.parametrize("dtype", [np.float16, np.longdouble, np.int8, np.uint64, ">f8", "<f4"])
def test_real_dtypes_are_converted_exactly(dtype):
    vertices = (V * 4).astype(dtype)
    expected = kdcast.KdTree((V * 4).astype(np.float32), F).intersect(O * 4, D)
    same_hits(kdcast.KdTree(vertices, F).intersect(O * 4, D), expected)


@pytest.mark.parametrize("kwargs", [dict(max_depth=2**70), dict(max_depth=10**9), dict(max_depth=2.5),
                                    dict(max_depth="3"), dict(traversal_cost=INF), dict(intersection_cost=NAN),
                                    dict(empty_bonus=-INF), dict(threads=2**70), dict(threads=10**6),
                                    dict(threads=True), dict(threads=-2**63), dict(clip="yes")])
def test_hostile_build_parameters(kwargs):
    def check(tree):
        # Accepted (e.g. clip="yes" read as truthy): the tree must still be a correct tree.
        same_hits(tree.intersect(O, D), kdcast.BruteForce(V, F).intersect(O, D))
    clear_or(lambda: kdcast.KdTree(V, F, **kwargs), check)


# ----------------------------------------------------------------------------------------------
# Rays and intervals.

@pytest.mark.parametrize("value", [NAN, INF, -INF, 1e39])
@pytest.mark.parametrize("which", ["origins", "directions"])
@pytest.mark.parametrize("row, column", [(0, 0), (2, 2)])
def test_non_finite_ray_values(tree, value, which, row, column):
    o, d = O.astype(np.float64), D.astype(np.float64)
    (o if which == "origins" else d)[row, column] = value
    with pytest.raises(ValueError, match=rf"{which}\[{row}\]"):
        tree.intersect(o, d)
    with pytest.raises(ValueError, match=rf"{which}\[{row}\]"):
        tree.occluded(o, d, 1.0)


@pytest.mark.parametrize("t_min, t_max", [
    (NAN, None), (0.0, NAN), (INF, None), (np.array([0.0, NAN, 0.0]), None), (0.0, np.array([1.0, 1.0, NAN])),
    (-INF, None), (0.0, -INF), (5.0, 1.0), (-1e39, None), (0.0, 1e39), (0.0, -0.0), (-0.0, 0.0),
    (np.float32(1.0), np.float32(1.0)), (0.0, np.array([[1.0, 1.0, 1.0]])), (0.0, np.ones(4)), ("0", None),
    (0.0, 1j), (0.0, [INF, INF, INF]), (np.array(0.5), np.array(3.0)), (0.0, True),
])
def test_hostile_intervals(tree, t_min, t_max):
    def check(hits):
        lo = np.asarray(t_min, np.float64)
        hi = np.asarray(INF if t_max is None else t_max, np.float64)
        assert_sane_hits(hits, t_min=np.clip(lo, -3.4e38, 3.4e38), t_max=np.clip(hi, -3.4e38, np.inf))
    clear_or(lambda: tree.intersect(O, D, t_min=t_min, t_max=t_max), check)
    clear_or(lambda: tree.occluded(O, D, INF if t_max is None else t_max, t_min=t_min),
             lambda occ: np.testing.assert_array_equal(np.asarray(occ).shape, (3,)))


def test_intervals_beyond_float32_mean_unbounded(tree):
    same_hits(tree.intersect(O, D, t_max=1e39), tree.intersect(O, D))
    same_hits(tree.intersect(O, D, t_min=-1e39), tree.intersect(O, D, t_min=-INF))
    assert not np.any(np.asarray(tree.intersect(O, D, t_max=-INF).triangle) >= 0)
    assert not np.any(np.asarray(tree.intersect(O, D, t_min=5.0, t_max=1.0).triangle) >= 0)


@pytest.mark.parametrize("origins, directions", [
    (O[0], D[0]), (O[:, :2], D[:, :2]), (np.zeros((3, 4)), np.zeros((3, 4))), (np.zeros(0), np.zeros(0)),
    (np.zeros((0, 0)), np.zeros((0, 0))), (O[None], D[None]), (np.float32(0), np.float32(1)),
    (O.astype(bool), D), (O, D.astype(np.complex64)), (O.astype(object), D), (O.astype(str), D), (None, D), (O, None),
    (O, D[:2]), (np.zeros((0, 3)), np.zeros((1, 3))),
])
@pytest.mark.parametrize("accel", [kdcast.KdTree, kdcast.BruteForce])
def test_wrong_ray_shapes_and_dtypes(accel, origins, directions):
    a = accel(V, F)

    def check(hits):  # only a single ray (3,) could be read as valid: it must be that ray
        same_hits(hits, a.intersect(np.reshape(origins, (-1, 3)), np.reshape(directions, (-1, 3))))
    clear_or(lambda: a.intersect(origins, directions), check)
    clear_or(lambda: a.occluded(origins, directions, 1.0), lambda occ: None)


@pytest.mark.parametrize("directions", [
    np.full((3, 3), 1e-45, np.float32),                 # denormal but not zero
    np.full((3, 3), 1e-300),                            # float64 that rounds to zero in float32
    np.array([[0.0, -0.0, 1e-38]] * 3, np.float32),
    np.full((3, 3), 3e38, np.float32),
])
def test_tiny_and_huge_directions(tree, directions):
    clear_or(lambda: tree.intersect(O, directions), assert_sane_hits)


# ----------------------------------------------------------------------------------------------
# Huge coordinates: float32-range values must give right answers or a clear refusal.

def centroid_ray_hit(scale):
    vertices = np.array([[scale, 0, 0], [0, scale, 0], [0, 0, scale]], np.float64)
    return vertices, np.array([[0, 1, 2]]), np.zeros((1, 3)), np.ones((1, 3)), scale / 3.0


@pytest.mark.parametrize("scale", [1e6, 1e9, 1e12])
def test_large_coordinates_hit(scale):
    v, f, o, d, expected = centroid_ray_hit(scale)
    for accel in (kdcast.KdTree(v, f), kdcast.BruteForce(v, f)):
        np.testing.assert_allclose(accel.intersect(o, d).t, expected, rtol=1e-6)


# Positions beyond kdcast's max_position (1e12) are refused: the watertight test's float32
# products (three coordinate differences) would overflow and silently lose the hit.
@pytest.mark.parametrize("scale", [1e13, 1e20, 1e30, 3e38])
def test_huge_coordinates_hit_or_are_refused(scale):
    v, f, o, d, expected = centroid_ray_hit(scale)
    for accel in (kdcast.KdTree, kdcast.BruteForce):
        clear_or(lambda: accel(v, f).intersect(o, d),
                 lambda hits: np.testing.assert_allclose(hits.t, expected, rtol=1e-5))


# ----------------------------------------------------------------------------------------------
# Absurd sizes: stride-0 views claim 2^40 rows without using memory. A refusal (MemoryError
# included: the request is for terabytes) is right; a crash is not. Run in a subprocess.

PRELUDE = """
import sys
sys.path.insert(0, {tests!r})
import numpy as np
from numpy.lib.stride_tricks import as_strided
import kdcast, geometry
V, F = geometry.subdivided_cube(1)
tree = kdcast.KdTree(V, F)
O = np.zeros((2, 3), np.float32); D = np.ones((2, 3), np.float32)
def huge(dtype, columns=3):
    shape = (2**40, columns) if columns else (2**40,)
    strides = (0, np.dtype(dtype).itemsize) if columns else (0,)
    return as_strided(np.zeros(max(columns, 1), dtype), shape=shape, strides=strides)
try:
    {call}
    print("RESULT")
except (ValueError, TypeError, MemoryError) as e:
    print("CLEAR", type(e).__name__, e)
"""


def isolated(call, timeout=60):
    code = PRELUDE.format(tests=os.path.dirname(os.path.abspath(__file__)), call=call)
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "OMP_NUM_THREADS": "1"})
    return proc.returncode, proc.stdout + proc.stderr


@pytest.mark.parametrize("call", [
    pytest.param("kdcast.KdTree(huge(np.float32), F)", id="vertices"),
    pytest.param("kdcast.KdTree(V, as_strided(np.zeros(3, np.int16), shape=(2**31 - 1, 3), strides=(0, 2)))", id="triangles"),
    pytest.param("tree.intersect(huge(np.float32), huge(np.float32))", id="rays", marks=pytest.mark.skipif(
        os.environ.get("KDCAST_UNDER_ASAN") == "1",
        reason="under ASan (scripts/sanitize.sh) operator new aborts instead of throwing std::bad_alloc")),
    pytest.param("tree.intersect(O, D, t_max=huge(np.float32, 0))", id="t_max"),
    pytest.param("kdcast.Scene(V, F, object_diffuse=huge(np.float32))", id="materials"),
    pytest.param("kdcast.collide(tree, huge(np.float32), [[0, 1, 2]])", id="collide"),
    pytest.param("kdcast.KdTree(V, as_strided(np.zeros(3, np.int32), shape=(2**31, 3), strides=(0, 4)))",
                 id="2^31 triangles"),
])
def test_absurd_sizes_are_refused_without_a_crash(call):
    rc, out = isolated(call)
    assert rc == 0, f"the interpreter died (status {rc}):\n{out[-2000:]}"
    assert "CLEAR" in out, out


# ----------------------------------------------------------------------------------------------
# Renderer and scene.

def render(scene, tree, view=VIEW, proj=PROJ, width=8, height=6, light=LIGHT, **kw):
    image, seconds = kdcast.render(scene, tree, view, proj, width, height, light, **kw)
    return image


def assert_sane_image(image, height=6, width=8):
    assert image.shape == (height, width, 3) and image.dtype == np.float32
    assert np.all(np.isfinite(image)) and np.all(image >= 0)


@pytest.mark.parametrize("matrix", ["view_inverse", "projection_inverse"])
@pytest.mark.parametrize("value", [NAN, INF, -INF])
@pytest.mark.parametrize("entry", [(0, 0), (3, 3), (1, 3)])
def test_non_finite_render_matrices(scene, tree, matrix, value, entry):
    view, proj = VIEW.copy(), PROJ.copy()
    (view if matrix == "view_inverse" else proj)[entry] = value
    with pytest.raises(ValueError, match=matrix):
        render(scene, tree, view, proj)


@pytest.mark.parametrize("view, proj", [
    (np.zeros((4, 4)), PROJ), (VIEW, np.zeros((4, 4))), (np.ones((4, 4)), PROJ), (VIEW, np.ones((4, 4))),
    (np.eye(3), PROJ), (VIEW, np.eye(4)[:, :3]), (VIEW.reshape(-1), PROJ), (VIEW.astype(object), PROJ),
    (VIEW.astype(complex), PROJ), (VIEW.astype(str), PROJ), (None, PROJ), (VIEW, "x"),
    (VIEW * 1e300, PROJ), (VIEW, PROJ * 1e-300), (VIEW * 1e-310, PROJ),
])
def test_singular_scaled_and_malformed_matrices(scene, tree, view, proj):
    def check(image):
        assert_sane_image(image)
        # Accepted only as a homogeneous rescaling of the well-formed camera: the same picture.
        np.testing.assert_allclose(image, render(scene, tree), atol=1e-6)
    clear_or(lambda: render(scene, tree, view, proj), check)


@pytest.mark.parametrize("light", [(NAN, 0, 0), (0, INF, 0), (0, 0, -INF), (0, 0), (0, 0, 0, 0), "abc", None,
                                   np.zeros((3, 1)), np.zeros((1, 3)), (1e300, 0, 5), (0.5, 0.5, 1.0)])
@pytest.mark.parametrize("shadows", [False, True])
def test_hostile_light_positions(scene, tree, light, shadows):
    clear_or(lambda: render(scene, tree, light=light, shadows=shadows), assert_sane_image)


@pytest.mark.parametrize("width, height", [(0, 6), (8, -1), (2**63, 6), (2**31, 1), (8.0, 6), ("8", 6), (True, 6),
                                           (None, 6), (8, NAN)])
def test_hostile_image_sizes(scene, tree, width, height):
    with pytest.raises(CLEAR):
        render(scene, tree, width=width, height=height)


@pytest.mark.parametrize("region", [(0, 0, 2**70, 6), (0, 0, NAN, 6), (-1, 0, 8, 6), (4, 0, 4, 6), (0, 0, 8),
                                    "0086", (0, 0, 8.0, 6), (0, 0, 9, 6)])
def test_hostile_regions(scene, tree, region):
    with pytest.raises(CLEAR):
        render(scene, tree, region=region)


@pytest.mark.parametrize("kwargs", [
    dict(object_diffuse=[[NAN, 0, 0]]), dict(object_diffuse=[[INF, 0, 0]]), dict(object_diffuse=[[-1, 0, 0]]),
    dict(object_diffuse=[[1e39, 0, 0]]), dict(object_diffuse=[[0.5, 0.5]]), dict(object_diffuse=[[0.5, 0.5, 0.5]] * 2,
                                                                               object_specular=[[0, 0, 0]]),
    dict(object_specular=[[0, NAN, 0]]), dict(object_specular=[[0, 0, INF]]), dict(object_roughness=[NAN]),
    dict(object_roughness=[INF]), dict(object_roughness=[-1.0]), dict(object_roughness=[[1.0]]),
    dict(object_diffuse=np.zeros((1, 3), complex)), dict(object_roughness=["a"]),
    dict(vertex_normals=np.full((8, 3), NAN)), dict(vertex_normals=np.full((8, 3), INF)),
    dict(vertex_normals=np.ones((7, 3))), dict(triangle_object=-np.ones(12, int)),
    dict(triangle_object=np.full(12, 2**40)), dict(triangle_object=np.full(12, 2**64 - 1, np.uint64)),
    dict(triangle_object=np.zeros(12)), dict(triangle_object=np.zeros(11, int)),
    dict(triangle_object=np.full(12, 5), object_diffuse=[[0.5, 0.5, 0.5]]),
])
def test_hostile_scene_arguments(kwargs):
    with pytest.raises(CLEAR):
        kdcast.Scene(V, F, **kwargs)


# Without material arrays the object count comes from max(triangle_object) + 1: a 12-element
# array of 2**31 - 1 once sized a 60 GB material table (std::bad_alloc); now a clear error or a
# scene that renders.
def test_huge_object_index_without_materials(tree):
    clear_or(lambda: kdcast.Scene(V, F, triangle_object=np.full(12, 2**31 - 1)),
             lambda s: assert_sane_image(render(s, tree)))


@pytest.mark.parametrize("kwargs, shading", [
    (dict(object_roughness=[3e38]), "brdf"), (dict(object_roughness=[0.0]), "brdf"),
    (dict(object_diffuse=[[0, 0, 0]], object_specular=[[1, 1, 1]]), "brdf"),
    (dict(vertex_normals=np.zeros((8, 3))), "simple"), (dict(vertex_normals=np.zeros((8, 3))), "brdf"),
    (dict(vertex_normals=np.full((8, 3), 1e-30)), "brdf"), (dict(vertex_normals=np.full((8, 3), 3e38)), "brdf"),
])
def test_extreme_but_valid_materials_render_finite_images(tree, kwargs, shading):
    smooth = "vertex_normals" in kwargs
    scene = kdcast.Scene(V, F, **kwargs)
    clear_or(lambda: render(scene, tree, shading=shading, smooth_normals=smooth, shadows=True), assert_sane_image)


def test_render_arguments_as_views_lists_and_read_only(scene, tree):
    expected = render(scene, tree)
    frozen_view, frozen_proj = VIEW.copy(), np.asfortranarray(PROJ)
    frozen_view.setflags(write=False)
    frozen_proj.setflags(write=False)
    big = np.zeros((8, 8))
    big[::2, ::2] = VIEW
    for view, proj, light in ((frozen_view, frozen_proj, np.array(LIGHT)), (VIEW.tolist(), PROJ.tolist(), list(LIGHT)),
                              (big[::2, ::2], PROJ.T.copy().T, np.array(LIGHT, np.float32)[::-1][::-1])):
        np.testing.assert_array_equal(render(scene, tree, view, proj, light=light), expected)


def test_progress_callbacks_that_misbehave(scene, tree):
    with pytest.raises(ZeroDivisionError):
        render(scene, tree, progress=lambda f: 1 / 0)
    with pytest.raises(TypeError):
        render(scene, tree, progress=lambda: True)      # wrong arity: its TypeError propagates
    with pytest.raises(TypeError):
        render(scene, tree, progress=42)
    assert_sane_image(render(scene, tree, progress=lambda f: None))
    assert_sane_image(render(scene, tree, progress=lambda f: np.float64(1.0)))


# ----------------------------------------------------------------------------------------------
# Collision queries.

@pytest.mark.parametrize("call", [
    lambda t: kdcast.collide(t, np.full((3, 3), NAN), [[0, 1, 2]]),
    lambda t: kdcast.collide(t, np.full((3, 3), INF), [[0, 1, 2]]),
    lambda t: kdcast.collide(t, np.zeros((3, 3)), [[0, 1, 3]]),
    lambda t: kdcast.collide(t, np.zeros((3, 3)), [[0, 1, -1]]),
    lambda t: kdcast.collide(t, np.zeros((3, 3)), [[0, 1, 2**63 - 1]]),
    lambda t: kdcast.collide(t, np.zeros((3, 3)), np.zeros((1, 3))),
    lambda t: kdcast.collide(t, np.zeros((3, 2)), [[0, 1, 2]]),
    lambda t: kdcast.collide(t, V, F, exclude=[12]),
    lambda t: kdcast.collide(t, V, F, exclude=[-1]),
    lambda t: kdcast.collide(t, V, F, exclude=[2**70]),
    lambda t: kdcast.collide(t, V, F, exclude=[[0]]),
    lambda t: kdcast.collide(t, V, F, exclude=[0.5]),
    lambda t: kdcast.collide(t, V, F, threads=0),
    lambda t: kdcast.collide("tree", V, F),
    lambda t: kdcast.collide_sphere(t, (0, 0, NAN), 1.0),
    lambda t: kdcast.collide_sphere(t, (0, 0, 0), NAN),
    lambda t: kdcast.collide_sphere(t, (0, 0, 0), INF),
    lambda t: kdcast.collide_sphere(t, (0, 0, 0), -1.0),
    lambda t: kdcast.collide_sphere(t, (0, 0), 1.0),
    lambda t: kdcast.collide_sphere(t, (0, 0, 0), "1"),
    lambda t: kdcast.collide_box(t, (NAN, 0, 0), (1, 1, 1)),
    lambda t: kdcast.collide_box(t, (0, 0, 0), (INF, 1, 1)),
    lambda t: kdcast.collide_box(t, (1, 1, 1), (0, 0, 0)),
    lambda t: kdcast.collide_box(t, (0, 0, 0), (1, 1)),
])
def test_hostile_collision_arguments(tree, call):
    with pytest.raises(CLEAR):
        call(tree)


def test_collision_extremes_give_correct_answers(tree):
    everything = np.arange(len(F))
    np.testing.assert_array_equal(kdcast.collide_sphere(tree, (0.5, 0.5, 0.5), 1e300), everything)
    np.testing.assert_array_equal(kdcast.collide_box(tree, (-1e300,) * 3, (1e300,) * 3), everything)
    assert len(kdcast.collide_sphere(tree, (0.5, 0.5, 0.5), 0.0)) == 0       # a point inside touches nothing
    assert len(kdcast.collide_box(tree, (0.5,) * 3, (0.5,) * 3)) == 0
    assert len(kdcast.collide(tree, np.zeros((0, 3)), np.zeros((0, 3), int))) == 0
    frozen = np.array(V)
    frozen.setflags(write=False)
    strided = np.zeros((16, 5), np.float32)
    strided[::2, 1:4] = V
    np.testing.assert_array_equal(kdcast.collide(tree, frozen, F), kdcast.collide(tree, strided[::2, 1:4], F[::-1][::-1]))


# ----------------------------------------------------------------------------------------------
# sweep_trace at hostile voxels.

@pytest.mark.parametrize("lower, upper", [
    (np.full(3, -3e38), np.full(3, 3e38)), (np.zeros(3), np.zeros(3)), (np.full(3, 0.5), np.full(3, 0.5)),
    (np.full(3, -INF), np.full(3, INF)), (np.full(3, NAN), np.ones(3)), (np.ones(3), np.zeros(3)),
    (np.zeros(2), np.ones(2)), (np.zeros((1, 3)), np.ones((1, 3))), (np.zeros(3, complex), np.ones(3)),
])
def test_sweep_trace_hostile_voxels(lower, upper):
    def check(trace):
        assert set(trace) >= {"events", "groups", "candidates", "best", "leaf_cost", "split"}
        assert trace["leaf_cost"] == pytest.approx(20.0 * len(F)) or trace["leaf_cost"] >= 0
    clear_or(lambda: kdcast.sweep_trace(V, F, lower, upper), check)


@pytest.mark.parametrize("vertices, origin, direction", [
    ([[-3.4e38, 0.0, 0.0], [0.3125, 0.5, 0.5], [0.375, 1.0, 1.0]],
     [0.2713603377342224, 0.8020435571670532, 0.8100297451019287],
     [-0.9388531446456909, 0.036984942853450775, -0.34232574701309204]),
    ([[-0.01302297, 0.00552292, -0.01866278], [0.9937223, 0.9946962, -0.00473877], [1.0113077, 1.0072206, 1.0085586]],
     [1.0, 3.4e38, 0.877311349], [0.0, -1.0, 0.0]),
], ids=["vertex-at-float-max", "origin-at-float-max"])
def test_overflowing_t_is_not_a_hit_at_infinity(vertices, origin, direction):
    """Found by tests/fuzz: near 3.4e38 the watertight test's t overflowed to a "hit" at t = inf.
    Such positions are beyond max_position now: refused clearly, or answered alike by both."""
    o, d = np.array([origin]), np.array([direction])
    answers = []
    for make in (kdcast.KdTree, kdcast.BruteForce):
        hits = clear_or(lambda: make(vertices, [[0, 1, 2]]).intersect(o, d),
                        lambda hits: assert_sane_hits(hits, triangles=1))
        answers.append(None if hits is None else (int(hits.triangle[0]), float(hits.t[0])))
    assert answers[0] == answers[1], f"KdTree {answers[0]} but BruteForce {answers[1]}"


def test_negative_t_min_tree_matches_brute_force_near_zero():
    case = np.load(os.path.join(os.path.dirname(os.path.abspath(__file__)), "negative_t_min_case.npz"))
    vertices, origin, direction = case["vertices"], case["origin"], case["direction"]
    triangles = np.arange(len(vertices)).reshape(-1, 3)
    brute = kdcast.BruteForce(vertices, triangles).intersect(origin, direction, t_min=-INF)
    for params in ({}, dict(clip=False), dict(traversal_cost=1.0, intersection_cost=1.0)):
        tree = kdcast.KdTree(vertices, triangles, **params).intersect(origin, direction, t_min=-INF)
        assert tree.t[0] == brute.t[0], f"{params}: tree t={tree.t[0]!r}, brute force t={brute.t[0]!r}"
