"""Geometry at the edge of what float32 and the SAH builder handle: watertightness of closed
meshes at extreme scales and offsets, rays that are axis-parallel (with 0 and -0 components),
start on split planes or on triangles, graze edges or stop exactly at a hit, and degenerate meshes
(zero-area, collinear, duplicated, coincident, coplanar, slivers, one huge triangle among many
tiny ones) that must build with bounded depth and references and still answer like BruteForce
and the float64 reference.

test_watertight.py and test_kdtree_properties.py cover the same questions at ordinary scale; this
file reuses their helpers and pushes the inputs to the extremes.
"""
import zlib

import numpy as np
import pytest

import kdcast

import geometry
import watchdog
import reference
from culled_reference import CulledReference
from test_kdtree_properties import assert_same_closest_hits
from test_watertight import assert_all_hit, surface_targets

# (scale, offset) where a unit mesh stays resolved by float32 (see test_extremes_scale.py).
EXTREMES = [(1e-4, 0.0), (1e-4, 1e-2), (1e-2, 10.0), (1.0, 1e3), (1.0, 1e6), (1e2, 1e6), (1e4, 0.0), (1e4, 1e6)]
EXTREME_IDS = [f"scale{s:g}-offset{o:g}" for s, o in EXTREMES]

# Bounds asserted for degenerate input (docs/robustness.md): references per triangle, and memory.
MAX_REFERENCES_PER_TRIANGLE = 8
MAX_BYTES_PER_TRIANGLE = 400
MEMORY_SLACK = 1 << 16


no_hang = watchdog.no_hang(120)


def shift_of(offset):
    return np.array([offset, -0.5 * offset, 0.25 * offset])


def f32(point):
    """A point as kdcast will store it. Ray origins are rounded before the direction to a target is
    taken, so the ray really passes through the target (test_watertight's helper rounds the origin
    afterwards, which at an offset of 1e6 moves the ray by up to 0.03 units)."""
    return np.asarray(point, dtype=np.float32).astype(np.float64)


def place(mesh, scale, offset):
    return geometry.transformed(mesh, offset=shift_of(offset), scale=scale)


# ----------------------------------------------------------------------------------------------
# Watertightness at the extremes.

def transversal_targets(mesh, eye, min_cosine=0.1):
    """Vertices and edge points (as test_watertight.surface_targets) where a ray from eye crosses
    the surface rather than grazing it: every triangle around the target faces the eye the same
    way, at |cos| > min_cosine. Decided from the stored facets, not from the ideal shape: at an
    offset of 1e6 a unit sphere is snapped to a 1/16 grid and its facets fold, so a point that
    faces the eye on the ideal sphere may sit on a local silhouette (where float32 may graze past)."""
    v, f = mesh[0].astype(np.float64), np.asarray(mesh[1])
    corners = v[f]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    to_eye = eye - corners.mean(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = np.einsum("fk,fk->f", normal, to_eye) / (np.linalg.norm(normal, axis=1) * np.linalg.norm(to_eye, axis=1))
    cosine = np.nan_to_num(cosine)  # a collapsed facet counts as grazing

    def clear(faces):
        c = cosine[faces]
        return bool(np.all(c > min_cosine) or np.all(c < -min_cosine))

    vertex_faces = [[] for _ in range(len(v))]
    edge_faces = {}
    for i, (a, b, c) in enumerate(f):
        for x in (a, b, c):
            vertex_faces[x].append(i)
        for p, q in ((a, b), (b, c), (c, a)):
            edge_faces.setdefault((min(p, q), max(p, q)), []).append(i)
    targets = [v[i] for i in range(len(v)) if vertex_faces[i] and clear(vertex_faces[i])]
    for (p, q), faces in edge_faces.items():
        if clear(faces):
            targets += [v[p] * (1 - s) + v[q] * s for s in (0.5, 0.25, 0.8125)]
    assert len(targets) > len(v), "too few transversal targets for the test to mean anything"
    return np.array(targets)


@pytest.mark.parametrize("scale, offset", EXTREMES, ids=EXTREME_IDS)
def test_icosphere_watertight_from_inside_and_outside(scale, offset):
    rng = np.random.default_rng(int(abs(np.log10(scale))) * 7 + 1)
    centre = shift_of(offset)
    mesh = place(geometry.transformed(geometry.icosphere(3), geometry.random_rotation(rng)), scale, offset)
    targets = surface_targets(mesh)
    for _ in range(2):
        assert_all_hit(mesh, f32(centre + rng.normal(size=3) * 0.2 * scale), targets)
    for _ in range(3):
        eye = f32(centre + geometry.random_directions(rng, 1)[0].astype(np.float64) * 3.0 * scale)
        assert_all_hit(mesh, eye, transversal_targets(mesh, eye))


@pytest.mark.parametrize("scale, offset", EXTREMES, ids=EXTREME_IDS)
def test_cube_with_shared_edges_watertight(scale, offset):
    mesh = place(geometry.subdivided_cube(3, (-1, -1, -1), (1, 1, 1)), scale, offset)
    targets = surface_targets(mesh)
    centre = shift_of(offset)
    rng = np.random.default_rng(3)
    for _ in range(2):
        assert_all_hit(mesh, f32(centre + rng.uniform(-0.7, 0.7, 3) * scale), targets)
    # From beyond a corner: the three faces seen from there, their outline left out.
    seen = np.all(targets - centre > -0.999 * scale, axis=1) & np.any(targets - centre >= 0.999 * scale, axis=1)
    assert_all_hit(mesh, f32(centre + np.array([3.0, 2.5, 2.0]) * scale), targets[seen])


@pytest.mark.parametrize("scale, offset", EXTREMES, ids=EXTREME_IDS)
def test_fan_around_one_vertex_watertight(scale, offset):
    hub = np.array([0.3, 0.2, 0.1])
    mesh = place(geometry.fan(16, hub, 1.0, 0.4), scale, offset)
    v = mesh[0].astype(np.float64)
    hub_placed = v[0]
    spokes = np.concatenate([hub_placed * (1 - s) + v[1:] * s for s in (0.25, 0.5, 0.75)])
    targets = np.concatenate([hub_placed[None], spokes])
    for eye in ((0.3, 0.2, 2.0), (0.9, -0.4, 1.5), (0.3, 0.2, -2.0), (-0.5, 0.6, -1.0)):
        assert_all_hit(mesh, f32(np.array(eye) * scale + shift_of(offset)), targets)


# ----------------------------------------------------------------------------------------------
# Special rays.

@pytest.mark.parametrize("scale, offset", [(1.0, 0.0)] + EXTREMES, ids=["unit"] + EXTREME_IDS)
def test_axis_parallel_rays_with_plus_and_minus_zero(scale, offset):
    """Rays along the axes through the grid vertices and edges of a subdivided cube: all hit at the
    exact distance, and a -0 component gives bit-identical answers to +0."""
    mesh = place(geometry.subdivided_cube(4, (0, 0, 0), (1, 1, 1)), scale, offset)
    shift = shift_of(offset)
    grid = np.linspace(0.0, 1.0, 5)
    origins, directions, expected = [], [], []
    for axis in range(3):
        others = [k for k in range(3) if k != axis]
        for sign in (1.0, -1.0):
            for a in grid:
                for b in grid:
                    o = np.zeros(3)
                    o[others[0]], o[others[1]] = a, b
                    o[axis] = -1.0 if sign > 0 else 2.0
                    d = np.zeros(3)
                    d[axis] = sign
                    origins.append(o)
                    directions.append(d)
    origins = (np.array(origins) * scale + shift).astype(np.float32)
    directions = (np.array(directions) * scale).astype(np.float32)
    v = mesh[0].astype(np.float64)
    # The exact t from the stored float32 coordinates: the face plane minus the origin, over |d|.
    lower, upper = v.min(axis=0), v.max(axis=0)
    axis_of = np.argmax(np.abs(directions), axis=1)
    rows = np.arange(len(origins))
    face = np.where(directions[rows, axis_of] > 0, lower[axis_of], upper[axis_of])
    expected = (face - origins[rows, axis_of].astype(np.float64)) / directions[rows, axis_of].astype(np.float64)
    minus_zero = np.where(directions == 0, np.float32(-0.0), directions)
    assert np.signbit(minus_zero[directions == 0]).all()
    for accel in (kdcast.KdTree(*mesh), kdcast.KdTree(*mesh, traversal_cost=1.0), kdcast.BruteForce(*mesh)):
        plus = accel.intersect(origins, directions)
        minus = accel.intersect(origins, minus_zero)
        assert np.all(np.asarray(plus.triangle) >= 0), f"{type(accel).__name__}: axis-parallel rays slipped through"
        np.testing.assert_allclose(np.asarray(plus.t, np.float64), expected, rtol=1e-6)
        np.testing.assert_array_equal(plus.t, minus.t)
        np.testing.assert_array_equal(plus.triangle, minus.triangle)
        np.testing.assert_array_equal(accel.occluded(origins, minus_zero, np.inf), True)


def split_planes(tree):
    """(axis, position, node lower, node upper) of every interior node, read from tree.boxes():
    a node's first child differs from it on exactly one axis, the split axis, at the split."""
    lower, upper, depth = tree.boxes()
    lower, upper, depth = np.asarray(lower, np.float64), np.asarray(upper, np.float64), np.asarray(depth)
    planes = []
    for i in range(len(depth) - 1):
        if depth[i + 1] == depth[i] + 1:  # the below child follows its parent
            differs = np.flatnonzero(upper[i + 1] != upper[i])
            if len(differs) == 1:
                axis = int(differs[0])
                planes.append((axis, upper[i + 1][axis], lower[i], upper[i]))
    return planes


@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (1e-4, 1e-2), (1e2, 1e6)], ids=["unit", "tiny", "far"])
def test_rays_starting_on_split_planes(scale, offset):
    rng = np.random.default_rng(11)
    base = geometry.combine(geometry.grid_soup(rng, 150), geometry.planar_soup(rng, 150), geometry.random_soup(rng, 150))
    mesh = place(base, scale, offset)
    tree = kdcast.KdTree(*mesh, traversal_cost=1.0)
    planes = split_planes(tree)
    assert len(planes) > 20
    origins, directions = [], []
    for axis, position, lo, hi in planes[:400]:
        for _ in range(6):
            o = rng.uniform(lo, hi)
            o[axis] = position
            d = geometry.random_directions(rng, 1)[0].astype(np.float64)
            kind = rng.integers(0, 3)
            if kind == 1:
                d[axis] = 0.0                      # running inside the split plane
            elif kind == 2:
                d[axis] = -0.0
                d[(axis + 1) % 3] = 0.0            # along a line inside the plane
            origins.append(o)
            directions.append(d)
    origins = np.array(origins, np.float32)
    directions = np.array(directions, np.float32)
    directions[np.all(directions == 0, axis=1)] = (0.0, 0.0, 1.0)
    assert np.any(np.isin(origins[:, 0], [p[1] for p in planes if p[0] == 0]))
    hits = tree.intersect(origins, directions)
    brute = kdcast.BruteForce(*mesh).intersect(origins, directions)
    assert_same_closest_hits(hits, brute, mesh[0], mesh[1], origins, directions, 0.0, None)
    ref = CulledReference(*mesh, origins, directions, reported=hits.triangle)
    problems = ref.violations(hits.t, hits.triangle)
    assert not problems, "\n".join(problems[:10])
    assert (np.asarray(hits.triangle) >= 0).mean() > 0.3


@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (1e-4, 0.0), (1e4, 1e6)], ids=["unit", "tiny", "far"])
def test_rays_starting_on_a_triangle_vertex(scale, offset):
    """From a vertex of a closed mesh, into the mesh: t = 0 on a triangle of that vertex is a
    hit (the interval is closed); with t_min just above 0 the far side is hit instead. Tree and
    linear list agree bit for bit either way."""
    mesh = place(geometry.icosphere(2), scale, offset)
    v, f = mesh
    centre = shift_of(offset)
    origins = v.copy()
    inward = (centre - v.astype(np.float64))
    rng = np.random.default_rng(2)
    directions = (inward + rng.normal(size=inward.shape) * 0.3 * scale).astype(np.float32)
    tree, brute = kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)
    at_zero = tree.intersect(origins, directions)
    assert_same_closest_hits(at_zero, brute.intersect(origins, directions), v, f, origins, directions, 0.0, None)
    tri = np.asarray(at_zero.triangle)
    assert np.all(tri >= 0)
    assert np.all(np.asarray(at_zero.t) == 0.0)
    owns = np.any(f[tri] == np.arange(len(v))[:, None], axis=1)
    assert owns.all(), "the t = 0 hit must be a triangle of the starting vertex"
    t_min = np.float32(1e-3)
    beyond = tree.intersect(origins, directions, t_min=t_min)
    assert_same_closest_hits(beyond, brute.intersect(origins, directions, t_min=t_min), v, f, origins, directions,
                             t_min, None)
    ref = CulledReference(v, f, origins, directions, t_min=t_min, reported=beyond.triangle)
    problems = ref.violations(beyond.t, beyond.triangle)
    assert not problems, "\n".join(problems[:10])
    far_side = (np.asarray(beyond.triangle) >= 0) & (np.asarray(beyond.t) > 0.5)
    assert far_side.mean() > 0.95


def test_rays_grazing_a_shared_edge():
    """A roof of two triangles meeting at a ridge on the x axis. Rays crossing the ridge line from
    below hit at the ridge; rays touching it from outside may or may not count, but tree and linear
    list decide alike and any hit is at the ridge; rays just above miss."""
    for scale, offset in [(1.0, 0.0), (1e-4, 0.0), (1e2, 1e6)]:
        shift = shift_of(offset)
        corners = np.array([[[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, -1.0]],
                            [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, -1.0]]])
        mesh = place(geometry.soup(corners), scale, offset)
        # The ridge line as stored: y and z of its float32 end points.
        ridge_y, ridge_z = float(mesh[0][0, 1]), float(mesh[0][0, 2])
        xs = np.linspace(-0.9, 0.9, 37) * scale + shift[0]
        ones = np.ones_like(xs)
        cases = {
            # From below, up through the ridge line: from inside the roof's wedge out, must hit.
            "through": (np.stack([xs, ridge_y * ones, ridge_z - 2.0 * scale * ones], 1), (0.0, 0.0, 1.0)),
            # Tangent from outside: horizontal rays along y exactly at the ridge's height.
            "tangent": (np.stack([xs, ridge_y - 2.0 * scale * ones, ridge_z * ones], 1), (0.0, 1.0, 0.0)),
            # Above the ridge by far more than rounding: must miss.
            "above": (np.stack([xs, ridge_y - 2.0 * scale * ones, ridge_z + 0.01 * scale * ones], 1), (0.0, 1.0, 0.0)),
        }
        tree, brute = kdcast.KdTree(*mesh, traversal_cost=1.0), kdcast.BruteForce(*mesh)
        for name, (o, d) in cases.items():
            o = o.astype(np.float32)
            d = np.tile(np.array(d, np.float32) * np.float32(scale), (len(o), 1))
            h = tree.intersect(o, d)
            assert_same_closest_hits(h, brute.intersect(o, d), *mesh, o, d, 0.0, None)
            hit = np.asarray(h.triangle) >= 0
            if name == "through":
                assert hit.all(), f"scale {scale} offset {offset}: rays through the ridge slipped through"
            if name == "above":
                assert not hit.any(), f"scale {scale} offset {offset}: rays above the ridge hit"
            if hit.any():
                p = o[hit].astype(np.float64) + np.asarray(h.t, np.float64)[hit, None] * d[hit]
                np.testing.assert_allclose(p[:, 2], ridge_z, atol=1e-5 * max(scale, abs(ridge_z)))


@pytest.mark.parametrize("scale, offset", [(1e-4, 0.0), (1.0, 1e6), (1e4, 1e6)], ids=["tiny", "far-unit", "far-huge"])
def test_t_max_exactly_at_a_hit(scale, offset):
    """Closed interval at the extremes: t_max (and t_min) equal to the reported t keep the hit."""
    mesh = place(geometry.subdivided_cube(3), scale, offset)
    rng = np.random.default_rng(5)
    lower, upper = geometry.bounds(mesh)
    origins, directions = geometry.rays_at_triangles(rng, mesh, 500, lower, upper)
    for accel in (kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)):
        first = accel.intersect(origins, directions)
        hit = np.asarray(first.triangle) >= 0
        assert hit.mean() > 0.5
        t = np.asarray(first.t)[hit]
        o, d = origins[hit], directions[hit]
        np.testing.assert_array_equal(accel.intersect(o, d, t_max=t).t, t)
        np.testing.assert_array_equal(accel.intersect(o, d, t_min=t, t_max=t).t, t)
        assert np.all(accel.occluded(o, d, t))
        # Just short of the hit: the next float32 below t excludes it (unless another ties).
        below = np.nextafter(t, np.float32(0))
        short = accel.intersect(o, d, t_max=below)
        assert np.all((np.asarray(short.triangle) < 0) | (np.asarray(short.t) <= below))


# ----------------------------------------------------------------------------------------------
# Degenerate meshes: build bounds, then the same answers as BruteForce and the reference.

def coincident(n):
    return geometry.as_mesh([[0.1, 0.2, 0.3], [0.9, 0.25, 0.4], [0.3, 0.8, 0.7]], np.zeros((n, 3), int) + [0, 1, 2])


def collinear_and_zero_area(rng, n):
    return geometry.degenerate_soup(rng, n)


def long_slivers(rng, n):
    a = rng.uniform(0, 1, (n, 3))
    a[:, 0] = -1e3
    b = a.copy()
    b[:, 0] = 1e3
    c = 0.5 * (a + b) + rng.normal(size=(n, 3)) * 1e-5
    return geometry.soup(np.stack([a, b, c], axis=1))


def huge_among_tiny(rng, n):
    centres = rng.uniform(0, 1, (n, 1, 3))
    tiny = centres + rng.uniform(-1e-3, 1e-3, (n, 3, 3))
    huge = np.array([[[-1e3, -1e3, 0.5], [1e3, -1e3, 0.52], [0.0, 1e3, 0.48]]])
    return geometry.soup(np.concatenate([tiny[: n // 2], huge, tiny[n // 2:]]))


def coplanar_overlapping(rng, n):
    corners = rng.uniform(0, 1, (n, 3, 3))
    corners[:, :, 2] = 0.5
    return geometry.soup(corners)


DEGENERATE = {
    "10k coincident": lambda rng: coincident(10000),
    "zero-area and collinear": lambda rng: collinear_and_zero_area(rng, 3000),
    "duplicates": lambda rng: geometry.duplicated(geometry.random_soup(rng, 1500, 0.03), rng, 1500),
    "flat grid in one plane": lambda rng: geometry.grid_patch(60, (0, 0, 0.5), (1, 0, 0), (0, 1, 0)),
    "long slivers": lambda rng: long_slivers(rng, 3000),
    "one huge among 20k tiny": lambda rng: huge_among_tiny(rng, 20000),
    "mixed": lambda rng: geometry.combine(coincident(500), collinear_and_zero_area(rng, 500), long_slivers(rng, 500),
                                          geometry.grid_patch(10, (0, 0, 0.25), (1, 0, 0), (0, 1, 0))),
    "200 overlapping in one plane": lambda rng: coplanar_overlapping(rng, 200),
}
DEGENERATE_CASES = list(DEGENERATE)


def degenerate_rays(rng, mesh, n):
    lower, upper = geometry.bounds(mesh)
    upper = np.minimum(upper, 2.0)
    lower = np.maximum(lower, -1.0)
    o1, d1 = geometry.rays_at_triangles(rng, mesh, n // 2, lower, upper)
    o2, d2 = geometry.random_rays(rng, n // 4, lower, upper)
    o3, d3 = geometry.axis_parallel_rays(rng, n - n // 2 - n // 4)
    return np.concatenate([o1, o2, o3]), np.concatenate([d1, d2, d3])




@pytest.mark.parametrize("clip", [True, False], ids=["clip", "no-clip"])
@pytest.mark.parametrize("name", DEGENERATE_CASES)
def test_degenerate_mesh_build_is_bounded(name, clip):
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    mesh = DEGENERATE[name](rng)
    n = len(mesh[1])
    stats = kdcast.KdTree(*mesh, clip=clip).stats
    assert stats["triangles"] == n
    assert stats["max_depth"] <= kdcast.KdTree.default_max_depth(n)
    assert stats["references"] <= MAX_REFERENCES_PER_TRIANGLE * n, \
        f"{stats['references'] / n:.1f} references per triangle"
    assert stats["memory_bytes"] <= MAX_BYTES_PER_TRIANGLE * n + MEMORY_SLACK, \
        f"{stats['memory_bytes'] / n:.0f} bytes per triangle"


@pytest.mark.parametrize("clip", [True, False], ids=["clip", "no-clip"])
@pytest.mark.parametrize("name", DEGENERATE_CASES)
def test_degenerate_mesh_answers_like_brute_force_and_reference(name, clip):
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    mesh = DEGENERATE[name](rng)
    n = len(mesh[1])
    tree = kdcast.KdTree(*mesh, clip=clip)
    rays = 150 if n >= 10000 else 400
    origins, directions = degenerate_rays(rng, mesh, rays)
    hits = tree.intersect(origins, directions)
    ref = CulledReference(*mesh, origins, directions, reported=hits.triangle)
    problems = ref.violations(hits.t, hits.triangle)
    assert not problems, "\n".join(problems[:10])
    occluded = np.asarray(tree.occluded(origins, directions, np.inf))
    assert not np.any(ref.sure_hit & ~occluded) and not np.any(occluded & ~ref.possible_hit)
    assert_same_closest_hits(hits, kdcast.BruteForce(*mesh).intersect(origins, directions), *mesh, origins, directions,
                             0.0, None)


def test_sliver_hit_outside_its_box_tree_and_brute_force_agree():
    """Minimal reproducer of the disagreement found on the "mixed" degenerate mesh."""
    corners = np.array([[[-1000.0, 0.7932276129722595, 0.040248434990644455],
                         [1000.0, 0.7932276129722595, 0.040248434990644455],
                         [9.155214684142265e-06, 0.7932236194610596, 0.04025030881166458]]])
    mesh = geometry.soup(corners)
    origin = np.array([[-1.6139787435531616, 0.9129573106765747, -0.17486438155174255]], np.float32)
    direction = np.array([[5.219700813293457, -1.001922369003296, 1.799957513809204]], np.float32)
    # The plain float64 answer is a miss; the nearest point of the hit BruteForce reports is
    # ~0.07 units from the triangle. Either answer is within float32's tolerance for so thin a
    # sliver, but the tree and the linear list must give the same one.
    assert reference.intersect(*mesh, origin, direction)[1][0] == -1
    tree = kdcast.KdTree(*mesh).intersect(origin, direction)
    brute = kdcast.BruteForce(*mesh).intersect(origin, direction)
    assert tree.triangle[0] == brute.triangle[0] and tree.t[0] == brute.t[0], (tree.t, brute.t)


def test_zero_area_triangles_are_never_hit_even_when_aimed_at_exactly():
    """Repeated-corner, collinear and point triangles, with rays through their corners and their
    midpoints, at a large offset too: never reported, by the tree or the linear list."""
    rng = np.random.default_rng(9)
    for scale, offset in [(1.0, 0.0), (1e4, 1e6)]:
        mesh = place(collinear_and_zero_area(rng, 300), scale, offset)
        corners = geometry.corners_of(mesh)
        targets = np.concatenate([corners.mean(axis=1), corners[:, 0], corners[:, 1]])
        origins = targets + geometry.random_directions(rng, len(targets)).astype(np.float64) * scale
        directions = (targets - origins).astype(np.float32)
        for accel in (kdcast.KdTree(*mesh), kdcast.BruteForce(*mesh)):
            assert np.all(np.asarray(accel.intersect(origins.astype(np.float32), directions).triangle) == -1)
        ref = reference.Reference(*mesh, origins.astype(np.float32)[:50], directions[:50])
        assert not ref.possible_hit.any()
