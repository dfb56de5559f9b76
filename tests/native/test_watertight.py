"""Watertightness: rays aimed exactly at vertices and edge points of closed meshes never slip
through, from inside or outside, with the kd-tree and with the linear list alike."""
import numpy as np
import pytest

import kdcast

import geometry


def edge_list(triangles):
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def surface_targets(mesh, fractions=(0.5, 0.25, 0.8125)):
    """Every vertex, and points along every edge at the given fractions (exact in float32 for the
    halves and quarters of an edge whose ends are exact)."""
    vertices, triangles = mesh
    v = vertices.astype(np.float64)
    edges = edge_list(triangles)
    points = [v]
    for s in fractions:
        points.append(v[edges[:, 0]] * (1 - s) + v[edges[:, 1]] * s)
    return np.concatenate(points)


def assert_all_hit(mesh, origins, targets, expect_t=None, atol=1e-5):
    origins = np.broadcast_to(np.asarray(origins, np.float64), targets.shape)
    directions = (targets - origins).astype(np.float32)
    origins = origins.astype(np.float32)
    for accel in (kdcast.KdTree(*mesh), kdcast.KdTree(*mesh, clip=False, traversal_cost=1.0),
                  kdcast.BruteForce(*mesh)):
        hits = accel.intersect(origins, directions)
        missed = np.flatnonzero(np.asarray(hits.triangle) < 0)
        assert len(missed) == 0, (f"{type(accel).__name__}: {len(missed)} of {len(targets)} rays slipped through, "
                                  f"e.g. origin {origins[missed[0]]} direction {directions[missed[0]]}")
        if expect_t is not None:
            np.testing.assert_allclose(hits.t, expect_t, atol=atol)
        occ = accel.occluded(origins, directions, np.inf)
        assert np.all(occ), f"{type(accel).__name__}: occluded() misses {np.flatnonzero(~np.asarray(occ))[:5]}"


@pytest.mark.parametrize("subdivisions", [1, 3])
def test_sphere_from_its_centre_at_vertices_and_edges(subdivisions):
    # Centred at the origin, the direction *is* the target: the rays pass exactly through the
    # vertices, and hit at t = 1 there (for targets on edges, just inside the unit sphere).
    mesh = geometry.icosphere(subdivisions)
    targets = surface_targets(mesh)
    assert_all_hit(mesh, np.zeros(3), targets)
    vertices_only = mesh[0].astype(np.float64)
    assert_all_hit(mesh, np.zeros(3), vertices_only, expect_t=1.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_sphere_transformed_from_inside_points(seed):
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-50, 50, 3)
    radius = 10.0 ** rng.uniform(-2, 2)
    mesh = geometry.transformed(geometry.icosphere(3), geometry.random_rotation(rng), centre, radius)
    targets = surface_targets(mesh)
    for _ in range(3):
        inside = centre + rng.normal(size=3) * 0.2 * radius
        assert_all_hit(mesh, inside, targets)


@pytest.mark.parametrize("seed", [0, 1])
def test_sphere_from_outside(seed):
    rng = np.random.default_rng(seed)
    mesh = geometry.transformed(geometry.icosphere(3), geometry.random_rotation(rng), (3.0, -2.0, 1.0))
    centre = np.array([3.0, -2.0, 1.0])
    targets = surface_targets(mesh)
    for _ in range(4):
        eye = centre + geometry.random_directions(rng, 1)[0].astype(np.float64) * 3.0
        # Targets facing the eye (away from the silhouette, where a float32 direction could
        # legitimately graze past): the rays cross the surface there.
        outward = targets - centre
        cosine = np.einsum("nk,nk->n", outward / np.linalg.norm(outward, axis=1, keepdims=True),
                           (eye - targets) / np.linalg.norm(eye - targets, axis=1, keepdims=True))
        assert_all_hit(mesh, eye, targets[cosine > 0.1])
        # Targets on the far side are reached through the near side: also all hit.
        assert_all_hit(mesh, eye, targets[cosine < -0.1])


@pytest.mark.parametrize("n", [1, 4])
def test_cube_with_shared_edges_from_inside(n):
    mesh = geometry.subdivided_cube(n, (-1, -1, -1), (1, 1, 1))
    targets = surface_targets(mesh)
    rng = np.random.default_rng(n)
    assert_all_hit(mesh, np.zeros(3), targets)
    for _ in range(3):
        assert_all_hit(mesh, rng.uniform(-0.7, 0.7, 3), targets)


def test_cube_edges_from_outside_diagonally():
    mesh = geometry.subdivided_cube(2, (0, 0, 0), (1, 1, 1))
    targets = surface_targets(mesh)
    # Only points on the three faces seen from beyond the (1, 1, 1) corner, and not on their
    # outline: a ray grazing a silhouette edge touches the mesh only there, and float32 rounding of
    # the shear may legitimately put it just outside both faces.
    on_front = np.any(targets == 1.0, axis=1) & np.all(targets > 0.0, axis=1)
    assert_all_hit(mesh, (3.0, 2.5, 2.0), targets[on_front])


def test_axis_parallel_rays_along_cube_faces_hit_the_edge_ahead():
    # A ray running inside the plane of one face (the face grazed edge-on) meets the face in front
    # of it exactly on an edge: it must hit there, at the exact distance.
    mesh = geometry.subdivided_cube(2, (0, 0, 0), (1, 1, 1))
    origins, directions, expected = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            for a in (0.0, 0.5, 1.0):
                for b in (0.0, 0.25, 1.0):
                    o = np.zeros(3)
                    others = [k for k in range(3) if k != axis]
                    o[others[0]], o[others[1]] = a, b
                    o[axis] = -1.0 if sign > 0 else 2.0
                    d = np.zeros(3)
                    d[axis] = sign
                    origins.append(o)
                    directions.append(d)
                    expected.append(1.0)
    origins, directions = np.array(origins, np.float32), np.array(directions, np.float32)
    for accel in (kdcast.KdTree(*mesh), kdcast.KdTree(*mesh, traversal_cost=1.0), kdcast.BruteForce(*mesh)):
        hits = accel.intersect(origins, directions)
        missed = np.flatnonzero(np.asarray(hits.triangle) < 0)
        assert len(missed) == 0, f"{type(accel).__name__}: rays {origins[missed]} {directions[missed]} missed"
        np.testing.assert_array_equal(hits.t, np.float32(1.0))


@pytest.mark.parametrize("height", [0.0, 0.4])
def test_fan_around_one_vertex(height):
    hub = np.array([0.3, 0.2, 0.1])
    mesh = geometry.fan(12, hub, 1.0, height)
    v = mesh[0].astype(np.float64)
    spokes = np.concatenate([hub * (1 - s) + v[1:] * s for s in (0.25, 0.5, 0.75)])
    targets = np.concatenate([hub[None], spokes])
    for eye in ((0.3, 0.2, 2.0), (0.9, -0.4, 1.5), (0.3, 0.2, -2.0), (-0.5, 0.6, -1.0)):
        assert_all_hit(mesh, np.array(eye), targets)
