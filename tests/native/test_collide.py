"""kdcast.collide / collide_box / collide_sphere against exact Python references.

The references use other algorithms than the C++ and exact arithmetic on the float32 inputs, so
"touching" means touching: triangle–triangle by the separating-axis theorem (both normals, the
nine edge cross products, and the in-plane edge normals for coplanar pairs) on integers (every
float32 value times a common power of two); triangle–box by clipping the triangle to the box
(Sutherland–Hodgman) in Fractions; triangle–sphere by the exact squared distance from the centre
to the triangle. Zero-area triangles never collide (as they are never hit by rays).
"""
import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast
from geometry import combine, grid_patch, icosphere, soup


# ---------------------------------------------------------------------------------------------
# Exact arithmetic helpers.

def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def exact_integers(*arrays):
    """float32 arrays -> nested tuples of Python ints, all scaled by one power of two (exact)."""
    values = [np.asarray(a, dtype=np.float32).astype(np.float64) for a in arrays]
    shift = 0
    for v in values:
        for x in v.ravel():
            shift = max(shift, Fraction(float(x)).denominator.bit_length() - 1)
    scale = 1 << shift
    to_int = lambda x: int(Fraction(float(x)) * scale)  # noqa: E731
    return [np.vectorize(to_int, otypes=[object])(v) for v in values]


def zero_area(t):
    return cross(sub(t[1], t[0]), sub(t[2], t[0])) == (0, 0, 0)


def sat_triangles_intersect(a, b):
    """Exact closed overlap of two triangles given as 3 tuples of ints each."""
    if zero_area(a) or zero_area(b):
        return False
    ea = [sub(a[1], a[0]), sub(a[2], a[1]), sub(a[0], a[2])]
    eb = [sub(b[1], b[0]), sub(b[2], b[1]), sub(b[0], b[2])]
    na, nb = cross(ea[0], ea[1]), cross(eb[0], eb[1])
    axes = [na, nb] + [cross(x, y) for x in ea for y in eb] + [cross(na, e) for e in ea] + [cross(nb, e) for e in eb]
    for axis in axes:
        if axis == (0, 0, 0):
            continue
        pa = [dot(p, axis) for p in a]
        pb = [dot(p, axis) for p in b]
        if max(pa) < min(pb) or max(pb) < min(pa):
            return False
    return True


def clip_triangle_touches_box(tri, lower, upper):
    """Exact: Sutherland–Hodgman clip of the triangle by the six closed half-spaces of the box."""
    poly = [tuple(Fraction(float(c)) for c in p) for p in tri]
    if zero_area(poly):
        return False
    for axis in range(3):
        for bound, sign in ((Fraction(float(lower[axis])), 1), (Fraction(float(upper[axis])), -1)):
            dist = lambda p: sign * (p[axis] - bound)  # noqa: E731  (>= 0: inside)
            out = []
            for i, p in enumerate(poly):
                q = poly[(i + 1) % len(poly)]
                dp, dq = dist(p), dist(q)
                if dp >= 0:
                    out.append(p)
                if (dp >= 0) != (dq >= 0):
                    s = dp / (dp - dq)
                    out.append(tuple(p[k] + (q[k] - p[k]) * s for k in range(3)))
            poly = out
            if not poly:
                return False
    return True


def squared_distance_to_triangle(p, tri):
    """Exact squared distance from point p to the closed triangle (Fractions)."""
    a, b, c = tri
    n = cross(sub(b, a), sub(c, a))
    # Inside the prism over the face: the projection lies in the triangle.
    d = sub(p, a)
    nn = dot(n, n)
    proj = tuple(p[k] - n[k] * dot(n, d) / nn for k in range(3))
    edge_signs = [dot(n, cross(sub(y, x), sub(proj, x))) for x, y in ((a, b), (b, c), (c, a))]
    if all(s >= 0 for s in edge_signs):
        return dot(n, d) ** 2 / nn
    best = None
    for x, y in ((a, b), (b, c), (c, a)):
        e = sub(y, x)
        t = min(max(dot(sub(p, x), e) / dot(e, e), 0), 1)
        q = tuple(x[k] + e[k] * t for k in range(3))
        dq = sub(p, q)
        best = dot(dq, dq) if best is None else min(best, dot(dq, dq))
    return best


def sphere_touches(tri, centre, radius):
    t = [tuple(Fraction(float(c)) for c in p) for p in tri]
    if zero_area(t):
        return False
    return squared_distance_to_triangle(tuple(Fraction(float(c)) for c in centre), t) <= Fraction(float(radius)) ** 2


def boxes_overlap(lo_a, hi_a, lo_b, hi_b):
    return np.all(lo_a <= hi_b, axis=-1) & np.all(lo_b <= hi_a, axis=-1)


def reference_collide(scene, query, exclude=()):
    """Sorted scene-triangle indices touching any query triangle, exactly."""
    sv, st_ = scene
    qv, qt = query
    sc = np.asarray(sv, dtype=np.float32).astype(np.float64)[np.asarray(st_, dtype=np.int64)]
    qc = np.asarray(qv, dtype=np.float32).astype(np.float64)[np.asarray(qt, dtype=np.int64)]
    if len(sc) == 0 or len(qc) == 0:
        return np.zeros(0, dtype=np.int32)
    si, qi = exact_integers(sc, qc)
    # Bounding boxes first (exact on float values), then the exact test.
    candidates = boxes_overlap(sc.min(1)[:, None], sc.max(1)[:, None], qc.min(1)[None], qc.max(1)[None])
    skip = set(int(e) for e in exclude)
    hits = []
    for s in range(len(sc)):
        if s in skip:
            continue
        a = tuple(tuple(p) for p in si[s])
        if any(sat_triangles_intersect(a, tuple(tuple(p) for p in qi[q])) for q in np.nonzero(candidates[s])[0]):
            hits.append(s)
    return np.array(hits, dtype=np.int32)


def accelerators(mesh):
    """The default tree, two differently built ones (no clipping / shallow, cheap traversal: deep)
    and the brute-force list: the query must not depend on how the tree was split."""
    return (kdcast.KdTree(*mesh), kdcast.KdTree(*mesh, clip=False, max_depth=3),
            kdcast.KdTree(*mesh, traversal_cost=1.0), kdcast.BruteForce(*mesh))


def assert_same_indices(got, expected):
    assert got.dtype == np.int32
    np.testing.assert_array_equal(got, np.asarray(expected, dtype=np.int32))


# ---------------------------------------------------------------------------------------------
# Triangle–triangle on hand-made configurations whose answer is known by construction.

BASE = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
PAIRS = {
    "shared vertex": ([(0, 0, 0), (-1, 0, 1), (0, -1, 1)], True),
    "shared edge, other plane": ([(0, 0, 0), (1, 0, 0), (0, 0, 1)], True),
    "vertex on the face": ([(0.25, 0.25, 0), (0.25, 0.25, 1), (1, 1, 1)], True),
    "edge pierces the face": ([(0.2, 0.2, -1), (0.2, 0.2, 1), (2, 2, 0)], True),
    "edges cross at one point": ([(0.5, -1, -1), (0.5, 1, 1), (0.5, -1, 1)], True),
    "edges pass 1e-3 apart": ([(0.5, -1.001, -1), (0.5, 0.999, 1), (0.5, -1.001, 1)], False),
    "vertex on an edge": ([(0.5, 0, 0), (0.5, -1, 0), (0.5, -1, 1)], True),
    "parallel plane 1e-3 above": ([(0, 0, 0.001), (1, 0, 0.001), (0, 1, 0.001)], False),
    "coplanar overlap": ([(0.2, 0.2, 0), (2, 0.2, 0), (0.2, 2, 0)], True),
    "coplanar, shared edge": ([(1, 0, 0), (0, 1, 0), (1, 1, 0)], True),
    "coplanar, shared vertex": ([(1, 0, 0), (2, 0, 0), (1, -1, 0)], True),
    "coplanar, disjoint": ([(0.6, 0.6, 0), (2, 0.6, 0), (0.6, 2, 0)], False),
    "coplanar, inside": ([(0.1, 0.1, 0), (0.3, 0.1, 0), (0.1, 0.3, 0)], True),
    "coplanar, around": ([(-1, -1, 0), (3, -1, 0), (-1, 3, 0)], True),
    "coplanar, 1e-3 gap": ([(1.001, 0, 0), (0, 1.001, 0), (1, 1, 0)], False),
    "zero-area crossing": ([(0.2, 0.2, -1), (0.2, 0.2, 1), (0.2, 0.2, 0)], False),
    "far away": ([(10, 10, 10), (11, 10, 10), (10, 11, 10)], False),
    "crossing planes, disjoint": ([(2, -1, -1), (2, 1, 1), (2.5, 0, 0)], False),
}


def symmetries():
    """Axis permutations and sign flips: exact in float, and they preserve touching."""
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            yield perm, np.array(signs, dtype=np.float64)


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_hand_made_pairs(name):
    other, expected = PAIRS[name]
    for k, (perm, signs) in enumerate(symmetries()):
        if k % 5:  # a spread of the 48 symmetries keeps the test quick
            continue
        offset = np.array([3.0, -2.0, 5.0])
        a = (np.array(BASE, dtype=np.float64)[:, perm] * signs + offset).astype(np.float32)
        b = (np.array(other, dtype=np.float64)[:, perm] * signs + offset).astype(np.float32)
        ai, bi = exact_integers(a, b)
        assert sat_triangles_intersect(tuple(map(tuple, ai)), tuple(map(tuple, bi))) == expected  # the reference
        for scene_tri, query_tri in ((a, b), (b, a)):
            for accel in accelerators(soup([scene_tri])):
                got = kdcast.collide(accel, query_tri, [[0, 1, 2]])
                assert_same_indices(got, [0] if expected else [])


# ---------------------------------------------------------------------------------------------
# Random soups against the exact reference, with and without the tree.

def random_soup(rng, n, spread=1.0, size=0.35):
    centres = rng.uniform(-spread, spread, (n, 1, 3))
    return soup(centres + rng.normal(scale=size, size=(n, 3, 3)))


def grid_soup_of(rng, n, cells=3):
    """Small triangles with corners on a half-integer grid: many exactly touching, coplanar and
    shared-edge pairs, and many that miss by one grid step."""
    base = rng.integers(0, 2 * cells, (n, 1, 3))
    return soup((base + rng.integers(0, 3, (n, 3, 3))) / 2.0)


@given(st.integers(0, 2 ** 32 - 1), st.booleans())
def test_random_soups_match_reference(seed, on_grid):
    rng = np.random.default_rng(seed)
    make = grid_soup_of if on_grid else random_soup
    scene = make(rng, int(rng.integers(1, 70)))
    query = make(rng, int(rng.integers(1, 8)))
    expected = reference_collide(scene, query)
    for accel in accelerators(scene):
        assert_same_indices(kdcast.collide(accel, *query), expected)


def test_sphere_mesh_through_floor():
    """The add-on's case: a moving ball against the floor it sinks into, its own triangles excluded."""
    floor = grid_patch(12, (-3.0, -3.0, 0.0), (6.0, 0.0, 0.0), (0.0, 6.0, 0.0))
    ball = icosphere(2, 0.7, (0.3, -0.2, 0.4))
    scene = combine(floor, ball)
    own = np.arange(len(floor[1]), len(scene[1]))
    expected = reference_collide(scene, ball, exclude=own)
    assert 4 <= len(expected) < len(floor[1])
    assert (expected < len(floor[1])).all()
    for accel in accelerators(scene):
        for threads in (1, 2):
            assert_same_indices(kdcast.collide(accel, *ball, exclude=own, threads=threads), expected)
    # Lifted clear of the floor, nothing touches.
    lifted = (ball[0] + np.float32([0, 0, 0.31]), ball[1])
    lifted_scene = combine(floor, lifted)
    for accel in accelerators(lifted_scene):
        assert len(kdcast.collide(accel, *lifted, exclude=own)) == 0


def test_exclude_and_degenerate_and_empty():
    scene = soup([BASE, [(0, 0, 0), (1, 0, 0), (2, 0, 0)], BASE])  # 1 is zero-area, 2 duplicates 0
    query = soup([[(0.2, 0.2, -1), (0.2, 0.2, 1), (2, 2, 0)]])
    for accel in accelerators(scene):
        assert_same_indices(kdcast.collide(accel, *query), [0, 2])
        assert_same_indices(kdcast.collide(accel, *query, exclude=[2]), [0])
        assert_same_indices(kdcast.collide(accel, *query, exclude=np.array([0, 2], dtype=np.uint8)), [])
        assert_same_indices(kdcast.collide(accel, *query, exclude=[]), [0, 2])
        assert_same_indices(kdcast.collide(accel, np.zeros((0, 3)), np.zeros((0, 3), dtype=int)), [])
        degenerate_query = soup([[(0.2, 0.2, -1), (0.2, 0.2, 1), (0.2, 0.2, 0)]])
        assert_same_indices(kdcast.collide(accel, *degenerate_query), [])
    empty = (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32))
    for accel in accelerators(empty):
        assert_same_indices(kdcast.collide(accel, *query), [])
        assert_same_indices(kdcast.collide_box(accel, (0, 0, 0), (1, 1, 1)), [])
        assert_same_indices(kdcast.collide_sphere(accel, (0, 0, 0), 1.0), [])


# ---------------------------------------------------------------------------------------------
# Boxes and spheres.

def reference_box(mesh, lower, upper, exclude=()):
    c = np.asarray(mesh[0], dtype=np.float32).astype(np.float64)[np.asarray(mesh[1], dtype=np.int64)]
    return np.array([i for i in range(len(c)) if i not in set(exclude) and clip_triangle_touches_box(c[i], lower, upper)],
                    dtype=np.int32)


def reference_sphere(mesh, centre, radius, exclude=()):
    c = np.asarray(mesh[0], dtype=np.float32).astype(np.float64)[np.asarray(mesh[1], dtype=np.int64)]
    return np.array([i for i in range(len(c)) if i not in set(exclude) and sphere_touches(c[i], centre, radius)],
                    dtype=np.int32)


BOX_CASES = {
    # (triangle, lower, upper, expected) for the unit box unless stated
    "inside": ([(0.2, 0.2, 0.2), (0.8, 0.2, 0.2), (0.2, 0.8, 0.8)], True),
    "touches a face": ([(1, 0.5, 0.5), (2, 0.5, 0.5), (2, 0.6, 0.7)], True),
    "touches a corner": ([(1, 1, 1), (2, 1, 1), (1, 2, 2)], True),
    "edge grazes an edge": ([(0.5, 1.5, 0.5), (1.5, 0.5, 0.5), (2, 2, 0.5)], True),
    "big triangle slices the box": ([(-5, -5, 0.5), (5, -5, 0.5), (0, 5, 0.5)], True),
    "edge through the corner": ([(1.2, 1.2, -1), (-1, 3, 1), (3, -1, 1)], True),
    "bounds overlap, plane misses": ([(3.1, 0, 0), (0, 3.1, 0), (0, 0, 3.1)], False),
    "just outside a face": ([(1.001, 0.5, 0.5), (2, 0.5, 0.5), (2, 0.6, 0.7)], False),
    "diagonal near miss": ([(2.1, 0, 0.5), (0, 2.1, 0.5), (2.1, 2.1, 0.5)], False),
    "diagonal through an edge": ([(2, 0, 0.5), (0, 2, 0.5), (2, 2, 0.5)], True),
}


@pytest.mark.parametrize("name", sorted(BOX_CASES))
def test_box_hand_made(name):
    tri, expected = BOX_CASES[name]
    mesh = soup([tri])
    assert len(reference_box(mesh, (0, 0, 0), (1, 1, 1))) == int(expected)
    for accel in accelerators(mesh):
        assert_same_indices(kdcast.collide_box(accel, (0, 0, 0), (1, 1, 1)), [0] if expected else [])


def test_sphere_hand_made():
    floor = soup([[(-1, -1, 0), (1, -1, 0), (0, 1, 0)]])
    cases = [((0, 0, 1), 1.0, True),            # tangent to the face from above
             ((0, 0, 1), 0.999, False),
             ((0, -2, 0), 1.0, True),           # tangent to the edge y = -1 in the plane
             ((0, -2.001, 0), 1.0, False),
             ((0, 3, 0), 2.0, True),            # touches the apex (0, 1, 0)
             ((0, 0, 0), 0.0, True),            # a point on the face
             ((0.1, 0.1, 0.05), 0.01, False)]   # a small ball hovering just above
    for centre, radius, expected in cases:
        assert len(reference_sphere(floor, centre, radius)) == int(expected)
        for accel in accelerators(floor):
            assert_same_indices(kdcast.collide_sphere(accel, centre, radius), [0] if expected else [])


@given(st.integers(0, 2 ** 32 - 1), st.booleans())
def test_random_boxes_and_spheres_match_reference(seed, on_grid):
    rng = np.random.default_rng(seed)
    mesh = grid_soup_of(rng, 50) if on_grid else random_soup(rng, 50)
    if on_grid:
        lower = rng.integers(0, 6, 3) / 2.0
        upper = lower + rng.integers(0, 4, 3) / 2.0
        centre, radius = rng.integers(0, 7, 3) / 2.0, float(rng.integers(0, 4)) / 2.0
    else:
        lower = rng.uniform(-1.2, 0.8, 3)
        upper = lower + rng.uniform(0, 1.0, 3)
        centre, radius = rng.uniform(-1, 1, 3), float(rng.uniform(0, 0.8))
    exclude = rng.choice(len(mesh[1]), 5, replace=False)
    box_expected = reference_box(mesh, lower, upper, exclude)
    sphere_expected = reference_sphere(mesh, centre, radius, exclude)
    for accel in accelerators(mesh):
        assert_same_indices(kdcast.collide_box(accel, lower, upper, exclude=exclude), box_expected)
        assert_same_indices(kdcast.collide_sphere(accel, centre, radius, exclude=exclude), sphere_expected)


# ---------------------------------------------------------------------------------------------
# Bad arguments.

@pytest.fixture(scope="module")
def tree():
    return kdcast.KdTree(*soup([BASE]))


@pytest.mark.parametrize("call,error,match", [
    (lambda t: kdcast.collide("tree", [[0, 0, 0]] * 3, [[0, 1, 2]]), TypeError, "accel must be a kdcast.KdTree"),
    (lambda t: kdcast.collide(t, [[0, 0, 0]] * 3, [[0, 1, 3]]), ValueError, r"query_triangles\[0\] has index 3"),
    (lambda t: kdcast.collide(t, [[0, 0, np.nan]] * 3, [[0, 1, 2]]), ValueError, r"query_vertices\[0\] has a NaN"),
    (lambda t: kdcast.collide(t, [[0, 0]] * 3, [[0, 1, 2]]), ValueError, r"query_vertices must have shape \(V, 3\)"),
    (lambda t: kdcast.collide(t, [[0, 0, 0]] * 3, [[0.0, 1, 2]]), TypeError, "query_triangles must have a integer"),
    (lambda t: kdcast.collide(t, [[0, 0, 0]] * 3, [[0, 1, 2]], exclude=[1]), ValueError, r"exclude\[0\] is 1"),
    (lambda t: kdcast.collide(t, [[0, 0, 0]] * 3, [[0, 1, 2]], exclude=[0.5]), TypeError, "exclude must have a integer"),
    (lambda t: kdcast.collide(t, [[0, 0, 0]] * 3, [[0, 1, 2]], threads=0), ValueError, "threads"),
    (lambda t: kdcast.collide_sphere(t, (0, 0, 0), -1.0), ValueError, "radius must be a finite number >= 0"),
    (lambda t: kdcast.collide_sphere(t, (0, 0, 0), float("nan")), ValueError, "radius"),
    (lambda t: kdcast.collide_sphere(t, (0, 0), 1.0), ValueError, "center must have 3 coordinates"),
    (lambda t: kdcast.collide_sphere(t, (0, np.inf, 0), 1.0), ValueError, "center has an infinite coordinate"),
    (lambda t: kdcast.collide_box(t, (0, 2, 0), (1, 1, 1)), ValueError, "lower must be <= upper"),
    (lambda t: kdcast.collide_box(t, (0, 0, 0), (1, np.nan, 1)), ValueError, "upper has a NaN"),
])
def test_bad_arguments_raise(tree, call, error, match):
    with pytest.raises(error, match=match):
        call(tree)
