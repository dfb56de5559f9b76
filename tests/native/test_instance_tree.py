"""kdcast.InstanceTree: a two-level tree answers like the flattened scene it stands for.

Every instance's triangles moved to world space in float64 make the flattened soup; the float64
reference (reference.py) says which hits float32 must find there and which it may. The InstanceTree
must agree on random and adversarial transforms (rotation, non-uniform scale, mirroring, shear,
tiny and huge scales, scenes far from the origin, exact duplicates), for closest and any hit, and
report the flattened scene's triangle as (instance, triangle in that instance's mesh).

A scene far from the origin is checked in coordinates relative to its centre: shifting the soup and
the ray origins by the same vector changes no hit, and keeps the reference's tolerances (which grow
with the coordinates' magnitude) as tight as for a scene at the origin.
"""
import numpy as np
import pytest
from hypothesis import given, strategies as st

import kdcast

import geometry
import instancing
import reference


def mesh_library(rng):
    """Unique meshes of different kinds: closed, random, coplanar and flat ones, and an empty one."""
    return [
        geometry.icosphere(1),
        geometry.torus(8, 4, 1.0, 0.35),
        geometry.random_soup(rng, 30, 0.4),
        geometry.grid_soup(rng, 24, 2),
        geometry.grid_patch(3, (-1.0, -1.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0)),  # flat: a planar box
        geometry.fan(7, (0.0, 0.0, 0.0), 1.0, 0.5),
        geometry.as_mesh(np.zeros((0, 3)), np.zeros((0, 3))),
    ]


CENTRES = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1500.0, -2250.0, 512.0), (1.0e6, -3.0e5, 2.0e4), (-4.0e7, 1.0e7, 3.0e6)]

BUILD = st.fixed_dictionaries({
    "traversal_cost": st.sampled_from([15.0, 1.0, 80.0]),
    "intersection_cost": st.sampled_from([20.0, 1.0, 200.0]),
    "empty_bonus": st.sampled_from([0.8, 1.0, 0.2]),
    "max_depth": st.sampled_from([None, None, 0, 1, 3]),
})


@st.composite
def instanced_scenes(draw, max_instances=24, max_rays=150, min_instances=0):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    library = mesh_library(rng)
    chosen = sorted(set(draw(st.lists(st.integers(0, len(library) - 1), min_size=1, max_size=4))))
    meshes = [library[k] for k in chosen]
    kinds = draw(st.sampled_from([instancing.TRANSFORM_KINDS, ("identity", "translation", "permutation"),
                                  ("rotation", "mirror"), ("non_uniform", "shear"), ("tiny", "rotation"),
                                  ("huge", "translation")]))
    centre = np.array(draw(st.sampled_from(CENTRES)))
    instances = draw(st.integers(min_instances, max_instances))
    spread = draw(st.sampled_from([4.0, 1.0, 0.0]))  # 0: every instance around one point, overlapping
    duplicates = draw(st.integers(0, 3))
    instance_mesh, matrices = instancing.random_scene(rng, meshes, instances, kinds, spread, centre, duplicates)
    corners, first = instancing.world_corners(meshes, instance_mesh, matrices)
    n = draw(st.integers(1, max_rays))
    origins, directions, local_origins = instancing.aimed_rays(rng, corners, n, centre, reach=12.0)
    return dict(meshes=meshes, instance_mesh=instance_mesh, matrices=matrices, corners=corners, first=first,
                centre=centre, origins=origins, directions=directions, local_origins=local_origins, rng=rng)


@st.composite
def intervals(draw, n):
    choice = draw(st.sampled_from(["default", "scalar", "per_ray"]))
    if choice == "default":
        return 0.0, None
    if choice == "scalar":
        return draw(st.sampled_from([0.0, 0.5, -1.0])), draw(st.sampled_from([np.inf, 5.0, 12.0]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    lo = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, 10.0, n)).astype(np.float32)
    hi = np.where(rng.random(n) < 0.3, np.inf, lo + rng.uniform(0.0, 20.0, n)).astype(np.float32)
    return lo, hi


def build(case, **params):
    trees = [kdcast.KdTree(v, t) for v, t in case["meshes"]]
    return kdcast.InstanceTree(trees, case["instance_mesh"], case["matrices"], **params)


def local_reference(case, t_min=0.0, t_max=None):
    """The float64 reference on the flattened soup, in coordinates relative to the scene's centre."""
    corners = case["corners"] - case["centre"]
    vertices = corners.reshape(-1, 3)
    triangles = np.arange(len(vertices)).reshape(-1, 3)
    return reference.Reference(vertices, triangles, case["local_origins"], case["directions"], t_min, t_max,
                               float64=True)


@given(case=instanced_scenes(), params=BUILD, data=st.data())
def test_intersect_matches_flattened_reference(case, params, data):
    tree = build(case, **params)
    t_min, t_max = data.draw(intervals(len(case["origins"])))
    hits = tree.intersect(case["origins"], case["directions"], t_min=t_min, t_max=t_max)
    instance, triangle = np.asarray(hits.instance), np.asarray(hits.triangle)
    assert instance.dtype == triangle.dtype == np.int32 and np.asarray(hits.t).dtype == np.float32
    assert np.array_equal(instance < 0, triangle < 0), "instance and triangle must miss together"
    assert np.all(np.isinf(np.asarray(hits.t)[instance < 0])), "a miss reports t = inf"
    assert np.all(np.asarray(hits.hit) == (instance >= 0))
    flat = instancing.flattened_index(case["first"], instance, triangle)
    problems = local_reference(case, t_min, t_max).closest_hit_violations(hits.t, flat, hits.u, hits.v)
    assert not problems, "\n".join(problems[:10])


@given(case=instanced_scenes(), params=BUILD, data=st.data())
def test_occluded_matches_flattened_reference(case, params, data):
    tree = build(case, **params)
    t_min, t_max = data.draw(intervals(len(case["origins"])))
    t_max = np.inf if t_max is None else t_max
    occluded = tree.occluded(case["origins"], case["directions"], t_max, t_min=t_min)
    assert np.asarray(occluded).dtype == np.bool_
    problems = local_reference(case, t_min, t_max).occluded_violations(occluded)
    assert not problems, "\n".join(problems[:10])
    # Any hit exactly when the closest hit in that interval exists.
    closest = tree.intersect(case["origins"], case["directions"], t_min=t_min, t_max=t_max)
    np.testing.assert_array_equal(np.asarray(occluded), np.asarray(closest.instance) >= 0)


@given(case=instanced_scenes(max_rays=100))
def test_hit_point_is_on_the_world_ray_and_the_instance_triangle(case):
    """t is the world ray's parameter and (u, v) the barycentrics in the instance's triangle: both
    name the same world point."""
    tree = build(case)
    hits = tree.intersect(case["origins"], case["directions"])
    hit = np.flatnonzero(np.asarray(hits.instance) >= 0)
    if not len(hit):
        return
    flat = instancing.flattened_index(case["first"], np.asarray(hits.instance)[hit], np.asarray(hits.triangle)[hit])
    c = case["corners"][flat] - case["centre"]
    u, v = np.asarray(hits.u, np.float64)[hit], np.asarray(hits.v, np.float64)[hit]
    on_triangle = c[:, 0] * (1 - u - v)[:, None] + c[:, 1] * u[:, None] + c[:, 2] * v[:, None]
    t = np.asarray(hits.t, np.float64)[hit]
    on_ray = case["local_origins"][hit] + case["directions"][hit].astype(np.float64) * t[:, None]
    size = np.max(np.abs(c - c.mean(axis=1, keepdims=True)), axis=(1, 2))
    reach = np.linalg.norm(case["directions"][hit].astype(np.float64), axis=1) * np.abs(t)
    tolerance = 1e-4 * np.maximum(size, 1e-3) + 1e-5 * reach
    assert np.all(np.abs(on_triangle - on_ray).max(axis=1) <= tolerance)


@given(case=instanced_scenes(max_rays=1), data=st.data())
def test_packets_give_the_single_ray_hits(case, data):
    """Coherent rays go through the tree 16 at a time (the top level as one packet, each mesh as
    KdTree's packets); every lane's answer is the one a ray alone gets, bit for bit."""
    if not len(case["corners"]):
        return
    rng = case["rng"]
    lo, hi = case["corners"].reshape(-1, 3).min(0), case["corners"].reshape(-1, 3).max(0)
    centre = (lo + hi) / 2
    eye = centre + geometry.random_directions(rng, 1)[0] * 2.5 * max(np.max(hi - lo), 1e-3)
    fov = data.draw(st.sampled_from([40.0, 5.0, 90.0]))
    o1, d1 = geometry.camera_rays(eye, centre, 16, 12, fov)              # primary rays: one origin
    points = case["corners"][rng.integers(0, len(case["corners"]), 96)].mean(axis=1)
    light = centre + np.array([0.3, -0.4, 1.0]) * np.max(hi - lo) * 2
    o2 = points.astype(np.float32)                                       # shadow rays: one target
    d2 = (light - points).astype(np.float32)
    origins, directions = np.concatenate([o1, o2]), np.concatenate([d1, d2])
    t_max = np.where(rng.random(len(origins)) < 0.5, np.inf, rng.uniform(0.5, 3.0, len(origins))).astype(np.float32)
    t_min = np.where(rng.random(len(origins)) < 0.8, 0.0, 1e-3).astype(np.float32)
    tree = build(case)
    together = tree.intersect(origins, directions, t_min=t_min, t_max=t_max)
    occluded = tree.occluded(origins, directions, t_max, t_min=t_min)
    for i in range(len(origins)):
        alone = tree.intersect(origins[i:i + 1], directions[i:i + 1], t_min=t_min[i:i + 1], t_max=t_max[i:i + 1])
        for name in ("t", "triangle", "instance", "u", "v"):
            assert np.array_equal(getattr(alone, name), getattr(together, name)[i:i + 1]), (i, name)
        assert tree.occluded(origins[i:i + 1], directions[i:i + 1], t_max[i:i + 1], t_min=t_min[i:i + 1])[0] == \
            occluded[i], i


def test_a_hit_is_the_flattened_trees_hit():
    """Against a KdTree over the flattened float32 soup: the same instance and triangle wherever the
    ray is clearly inside a triangle, t within a few float32 ulps."""
    rng = np.random.default_rng(5)
    meshes = [geometry.icosphere(2), geometry.torus(16, 8)]
    instance_mesh, matrices = instancing.random_scene(rng, meshes, 60, ("rotation", "non_uniform", "mirror"), 6.0)
    corners, first = instancing.world_corners(meshes, instance_mesh, matrices)
    flat_v = corners.reshape(-1, 3).astype(np.float32)
    flat_t = np.arange(len(flat_v)).reshape(-1, 3)
    origins, directions, _ = instancing.aimed_rays(rng, corners, 4000, (0, 0, 0), 30.0)
    two_level = kdcast.InstanceTree([kdcast.KdTree(*m) for m in meshes], instance_mesh, matrices)
    # t_min leaves out the surface a ray starts on, which either may or may not see at t ~ 0.
    t_min = 1e-3
    flat = kdcast.KdTree(flat_v, flat_t).intersect(origins, directions, t_min=t_min)
    hits = two_level.intersect(origins, directions, t_min=t_min)
    index = instancing.flattened_index(first, hits.instance, hits.triangle)
    ref = reference.Reference(flat_v, flat_t, origins, directions, t_min=t_min)
    clear = ref.sure_hit & (np.asarray(flat.triangle) == ref.sure_triangle)
    assert clear.mean() > 0.5
    np.testing.assert_array_equal(index[clear], np.asarray(flat.triangle)[clear])
    t_a, t_b = np.asarray(hits.t)[clear], np.asarray(flat.t)[clear]
    assert np.all(np.abs(t_a - t_b) <= 64 * np.spacing(np.maximum(np.abs(t_b), 1.0)))
    assert np.array_equal(np.asarray(hits.instance) >= 0, np.asarray(flat.triangle) >= 0) or \
        np.mean((np.asarray(hits.instance) >= 0) != (np.asarray(flat.triangle) >= 0)) < 0.002


def test_ties_go_to_the_lower_instance_then_the_lower_triangle():
    """Coincident instances (the same mesh and matrix) tie at exactly the same t: the flattened
    scene's lower index wins, the lower instance, whatever order the traversal meets them in."""
    v, t = geometry.icosphere(1)
    rng = np.random.default_rng(2)
    m = instancing.transform(rng, "rotation")
    other = instancing.transform(rng, "translation")
    other[:3, 3] = (9.0, 0.0, 0.0)
    matrices = np.stack([other, m, m, m])
    tree = kdcast.InstanceTree([kdcast.KdTree(v, t)], [0, 0, 0, 0], matrices)
    o, d, _ = instancing.aimed_rays(rng, instancing.world_corners([(v, t)], [0], m[None])[0], 500, (0, 0, 0), 10.0)
    hits = tree.intersect(o, d)
    hit = np.asarray(hits.instance) >= 0
    assert hit.mean() > 0.3
    # Instance 0 stands apart (rays in random directions may meet it); 2 and 3 always tie with 1.
    assert 1 in set(np.asarray(hits.instance)[hit]) and not {2, 3} & set(np.asarray(hits.instance)[hit])


def test_duplicated_triangles_in_one_mesh_tie_to_the_lower_triangle():
    v, t = geometry.icosphere(1)
    doubled = geometry.combine((v, t), (v, t))
    tree = kdcast.InstanceTree([kdcast.KdTree(*doubled)], [0], np.eye(4)[None])
    o, d = geometry.rays_at_triangles(np.random.default_rng(3), doubled, 300, (-1, -1, -1), (1, 1, 1))
    hits = tree.intersect(o, d)
    assert np.all(np.asarray(hits.triangle)[np.asarray(hits.instance) >= 0] < len(t))


def test_t_is_the_world_parameter_of_an_unnormalised_direction():
    """The direction is carried through the inverse without renormalising: t means the same in
    world space for any direction length and any instance scale."""
    v, t = geometry.icosphere(2)
    m = np.diag([3.0, 0.5, 2.0, 1.0])
    m[:3, 3] = (0.0, 0.0, 10.0)
    tree = kdcast.InstanceTree([kdcast.KdTree(v, t)], [0], m[None])
    for length in (1.0, 1e-3, 250.0):
        hits = tree.intersect([[0.0, 0.0, 0.0]], [[0.0, 0.0, length]])
        # The sphere's lowest point in world space is at z = 10 - 2 (scale 2 along z).
        assert hits.instance[0] == 0
        assert abs(hits.t[0] * length - 8.0) <= 1e-5 * 8.0


def test_mirrored_instance_hits_the_mirrored_surface():
    v, t = geometry.icosphere(2, 1.0, (2.0, 0.0, 0.0))  # a sphere at x = 2 in object space
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])              # ... seen at x = -2 in world space
    tree = kdcast.InstanceTree([kdcast.KdTree(v, t)], [0], mirror[None])
    hits = tree.intersect([[-10.0, 0.0, 0.0], [10.0, 0.0, 0.0]], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(hits.t, [7.0, 11.0], rtol=1e-3)  # the near faces, x = -3 and x = -1
    assert list(hits.instance) == [0, 0]


@pytest.mark.parametrize("offset", [0.0, 1e4, 1e6, 1e9])
def test_far_from_the_origin_the_instance_keeps_its_precision(offset):
    """A mesh moved far away is hit as precisely as at the origin: the ray enters the mesh in object
    space, near the mesh, where float32 still resolves it. (A flattened float32 soup 1e6 away would
    have its 1 cm sphere's vertices rounded to 6 cm steps.)"""
    v, t = geometry.icosphere(3, 1e-2)  # 1 cm across
    m = np.eye(4)
    m[:3, 3] = (offset, -offset, 0.5 * offset)
    tree = kdcast.InstanceTree([kdcast.KdTree(v, t)], [0], m[None])
    rng = np.random.default_rng(0)
    target = rng.normal(size=(200, 3)) * 3e-3  # most within the sphere's outline
    origins = (m[:3, 3] + (0.3, -0.2, -1.0)).astype(np.float32)[None].repeat(200, 0)
    directions = (m[:3, 3] + target - origins.astype(np.float64)).astype(np.float32)
    hits = tree.intersect(origins, directions)
    # The float64 reference on the mesh itself, with the rays in the mesh's own coordinates (the
    # translation subtracted exactly): what an exact computation finds.
    local = origins.astype(np.float64) - m[:3, 3]
    ref = reference.Reference(v, t, local, directions, float64=True)
    problems = ref.closest_hit_violations(hits.t, hits.triangle, hits.u, hits.v)
    assert not problems, "\n".join(problems[:10])
    # Where the nearest hit is clearly inside its triangle: the same triangle and t, within four
    # float32 steps of t (each rounds t a few times, differently), as the mesh's own KdTree gives for the rays moved to the mesh (exactly:
    # the difference of the origins and the offset is a float32 here).
    assert np.array_equal(local.astype(np.float32).astype(np.float64), local)
    at_origin = kdcast.KdTree(v, t).intersect(local.astype(np.float32), directions)
    t_ref, tri_ref, _, _ = reference.intersect(v, t, local, directions, float64=True)
    clear = ref.sure_hit & (ref.sure_triangle == tri_ref) & (np.asarray(at_origin.triangle) == tri_ref)
    assert clear.mean() > 0.5
    np.testing.assert_array_equal(np.asarray(hits.triangle)[clear], tri_ref[clear])
    t_hit, t_plain = np.asarray(hits.t)[clear], np.asarray(at_origin.t)[clear]
    assert np.all(np.abs(t_hit - t_plain) <= 4 * np.spacing(t_plain))


def test_no_instances_every_ray_misses():
    tree = kdcast.InstanceTree([kdcast.KdTree(*geometry.icosphere(1))], np.zeros(0, np.int32), np.zeros((0, 4, 4)))
    o = np.zeros((5, 3), np.float32)
    d = geometry.random_directions(np.random.default_rng(0), 5)
    hits = tree.intersect(o, d)
    assert np.all(np.asarray(hits.instance) == -1) and np.all(np.asarray(hits.triangle) == -1)
    assert np.all(np.isinf(hits.t))
    assert not np.any(tree.occluded(o, d, np.inf))
    empty = kdcast.InstanceTree([], [], [])
    assert not np.any(empty.occluded(o, d, np.inf))
    assert empty.stats["instances"] == 0 and empty.stats["unique_triangles"] == 0
    assert len(empty.intersect(np.zeros((0, 3)), np.zeros((0, 3)))) == 0


def test_instances_of_an_empty_mesh_are_never_hit():
    empty = kdcast.KdTree(np.zeros((0, 3)), np.zeros((0, 3), np.int32))
    sphere = kdcast.KdTree(*geometry.icosphere(1))
    m = np.stack([np.eye(4)] * 3)
    m[2, :3, 3] = (5.0, 0.0, 0.0)
    tree = kdcast.InstanceTree([empty, sphere], [0, 1, 0], m)
    hits = tree.intersect([[-5.0, 0.0, 0.0], [10.0, 0.0, 0.0]], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    assert list(hits.instance) == [1, 1]
    lower, upper = tree.world_boxes()
    assert np.all(lower[[0, 2]] > upper[[0, 2]]), "an empty mesh has an empty world box"


# ----------------------------------------------------------------------------------------------
# update(), stats, boxes.

def same_tree(a, b):
    for x, y in zip(a.boxes(), b.boxes()):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.leaf_mask(), b.leaf_mask())
    for x, y in zip(a.leaf_instances(), b.leaf_instances()):
        assert (x is None and y is None) or np.array_equal(x, y)
    for x, y in zip(a.world_boxes(), b.world_boxes()):
        np.testing.assert_array_equal(x, y)
    assert without_top_level(a.stats) == without_top_level(b.stats)


def moved_case(case, moved, rays):
    """`case` with the instances moved: the flattened soup and rays aimed at it again."""
    corners, first = instancing.world_corners(case["meshes"], case["instance_mesh"], moved)
    origins, directions, local_origins = instancing.aimed_rays(case["rng"], corners, rays, case["centre"], reach=12.0)
    return dict(case, matrices=moved, corners=corners, first=first, origins=origins, directions=directions,
                local_origins=local_origins)


@st.composite
def moves(draw, case):
    """New transforms for the instances of `case`: a jitter of each (the small move a refit keeps),
    some instances moved anywhere, or all of them drawn again."""
    rng = case["rng"]
    m = case["matrices"].copy()
    kind = draw(st.sampled_from(["jitter", "some", "all"]))
    if kind == "jitter":
        m[:, :3, 3] += rng.uniform(-1.0, 1.0, (len(m), 3)) * draw(st.sampled_from([1e-3, 0.05, 0.5]))
        return m
    fresh = instancing.random_scene(rng, case["meshes"], len(m), instancing.TRANSFORM_KINDS, 4.0, case["centre"])[1]
    if kind == "all" or not len(m):
        return fresh.reshape(m.shape)
    chosen = rng.random(len(m)) < 0.3
    m[chosen] = fresh[chosen]
    return m


@given(case=instanced_scenes(max_rays=80), params=BUILD, data=st.data())
def test_update_matches_the_flattened_reference_and_a_fresh_build(case, params, data):
    """Whether update() refits or rebuilds, its hits are the moved scene's flattened hits, and those
    of a fresh InstanceTree (the same instance and triangle; t up to the float rounding both allow)."""
    tree = build(case, **params)
    moved = data.draw(moves(case))
    trees_before = tree.meshes
    tree.update(moved)
    assert tree.stats["top_level"] in ("refit", "rebuilt")
    np.testing.assert_array_equal(tree.instance_matrix, moved)
    assert all(a is b for a, b in zip(tree.meshes, trees_before)), "update keeps the meshes' trees"
    after = moved_case(case, moved, len(case["origins"]))
    hits = tree.intersect(after["origins"], after["directions"])
    flat = instancing.flattened_index(after["first"], np.asarray(hits.instance), np.asarray(hits.triangle))
    problems = local_reference(after).closest_hit_violations(hits.t, flat, hits.u, hits.v)
    assert not problems, "\n".join(problems[:10])
    occluded = tree.occluded(after["origins"], after["directions"], np.inf)
    problems = local_reference(after).occluded_violations(occluded)
    assert not problems, "\n".join(problems[:10])
    fresh = kdcast.InstanceTree(trees_before, case["instance_mesh"], moved, **params)
    b = fresh.intersect(after["origins"], after["directions"])
    for name in ("triangle", "instance"):
        np.testing.assert_array_equal(getattr(hits, name), getattr(b, name), err_msg=name)
    np.testing.assert_allclose(hits.t, b.t, rtol=1e-6, atol=0)
    for x, y in zip(tree.world_boxes(), fresh.world_boxes()):
        np.testing.assert_array_equal(x, y)
    if tree.stats["top_level"] == "rebuilt":
        same_tree(tree, fresh)


def grid_of_spheres(side=8):
    sphere = kdcast.KdTree(*geometry.icosphere(1))
    m = np.stack([np.eye(4)] * side**3)
    m[:, :3, 3] = np.stack(np.meshgrid(*[np.arange(side) * 3.0] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    return [sphere], np.zeros(len(m), np.int32), m


def grid_of_turned_rings(side=20):
    """Rings on a square grid, each turned at random: the benchmark's layout, small."""
    ring = kdcast.KdTree(*geometry.torus(12, 6, 1.0, 0.35))
    rng = np.random.default_rng(11)
    m = np.stack([np.eye(4)] * side**2)
    for i in range(len(m)):
        m[i, :3, :3] = geometry.random_rotation(rng) * rng.uniform(0.7, 1.3)
        m[i, :3, 3] = (3.0 * (i % side), 3.0 * (i // side), 0.0)
    return [ring], np.zeros(len(m), np.int32), m


def without_top_level(stats):
    s = dict(stats)
    s.pop("build_seconds"), s.pop("top_level")
    return s


def test_a_small_move_refits_and_keeps_the_planes():
    meshes, instance_mesh, m = grid_of_turned_rings()
    tree = kdcast.InstanceTree(meshes, instance_mesh, m)
    assert tree.stats["top_level"] == "built"
    built = dict(tree.stats)
    planes = tree.boxes()
    rng = np.random.default_rng(3)
    moved = m.copy()
    centre = m[:, :3, 3].mean(axis=0)
    moved[:, :3, 3] = centre + (m[:, :3, 3] - centre) * 0.999  # inside the root cell (growing it: below)
    tree.update(moved)
    assert tree.stats["top_level"] == "refit"
    for x, y in zip(planes, tree.boxes()):
        np.testing.assert_array_equal(x, y)  # the same nodes and cells
    assert tree.stats["nodes"] == built["nodes"] and tree.stats["leaves"] == built["leaves"]
    assert built["sah_cost"] < tree.stats["sah_cost"] <= 1.25 * built["sah_cost"]
    # The refit's stats describe the tree kept: its own references, every instance in some leaf.
    leaves = [x for x in tree.leaf_instances() if x is not None]
    assert sum(len(x) for x in leaves) == tree.stats["references"] > built["references"]
    assert set(np.concatenate(leaves).tolist()) == set(range(len(m)))
    assert all(np.all(np.diff(x) > 0) for x in leaves), "each leaf's instances ascend, as the builder's"
    # A chain of moves is measured against the last full build (its cost per ray through the root
    # times the root's area, since a refit may grow the root), so it cannot drift.
    last_build = built["sah_cost"] * box_area(planes[0][0], planes[1][0])
    kinds = []
    for step in range(8):
        moved[:, :3, 3] += rng.uniform(-0.3, 0.3, (len(m), 3))
        tree.update(moved)
        kinds.append(tree.stats["top_level"])
        cost = tree.stats["sah_cost"] * box_area(tree.bounds)
        if kinds[-1] == "refit":
            assert cost <= 1.25 * last_build * (1 + 1e-12)
        else:
            last_build = cost
    assert "rebuilt" in kinds, kinds


def box_area(lower, upper=None):
    if upper is None:
        lower, upper = lower
    d = np.asarray(upper, np.float64) - np.asarray(lower, np.float64)
    return 2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])


def test_a_move_past_the_root_cell_grows_it_and_still_hits_every_instance():
    meshes, instance_mesh, m = grid_of_turned_rings(10)
    tree = kdcast.InstanceTree(meshes, instance_mesh, m)
    root = [np.array(b) for b in tree.bounds]
    moved = m.copy()
    moved[:, :3, 3] += (0.01, -0.01, 0.01)  # the outer rings cross the old root's faces
    tree.update(moved)
    assert tree.stats["top_level"] == "refit"
    lo, hi = [np.array(b) for b in tree.bounds]
    assert np.all(lo <= root[0]) and np.all(hi >= root[1]) and (np.any(lo < root[0]) or np.any(hi > root[1]))
    wl, wh = tree.world_boxes()
    assert np.all(wl >= lo) and np.all(wh <= hi)
    # A ray down onto the centre of every ring's box finds that ring or one above it.
    centres = (wl + wh) / 2
    origins = centres.copy()
    origins[:, 2] = hi[2] + 1.0
    fresh = kdcast.InstanceTree(meshes, instance_mesh, moved)
    directions = np.tile([0.0, 0.0, -1.0], (len(m), 1))
    a, b = tree.intersect(origins, directions), fresh.intersect(origins, directions)
    for name in ("instance", "triangle"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_allclose(a.t, b.t, rtol=1e-6)
    assert np.mean(np.asarray(a.instance) >= 0) > 0.3


@pytest.mark.parametrize("move", ["far_outside_the_root", "into_a_corner"])
def test_a_big_move_rebuilds_as_a_fresh_build(move):
    meshes, instance_mesh, m = grid_of_spheres()
    tree = kdcast.InstanceTree(meshes, instance_mesh, m)
    moved = m.copy()
    if move == "far_outside_the_root":
        moved[0, :3, 3] = (1000.0, 0.0, 0.0)  # the root cell would grow 40-fold
    else:
        moved[:, :3, 3] *= 0.2  # every instance crowded into one corner of the old cell
    tree.update(moved)
    assert tree.stats["top_level"] == "rebuilt"
    fresh = kdcast.InstanceTree(meshes, instance_mesh, moved)
    for x, y in zip(tree.boxes(), fresh.boxes()):
        np.testing.assert_array_equal(x, y)
    assert without_top_level(tree.stats) == without_top_level(fresh.stats)


def test_update_refuses_another_instance_count_and_keeps_the_tree():
    tree = kdcast.InstanceTree([kdcast.KdTree(*geometry.icosphere(1))], [0, 0], np.stack([np.eye(4)] * 2))
    with pytest.raises(ValueError, match=r"instance_matrix has 3 matrices but there are 2 instances"):
        tree.update(np.stack([np.eye(4)] * 3))
    bad = np.stack([np.eye(4)] * 2)
    bad[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match=r"instance_matrix\[1\] has a NaN entry"):
        tree.update(bad)
    assert tree.stats["instances"] == 2
    np.testing.assert_array_equal(tree.instance_matrix, np.stack([np.eye(4)] * 2))


@given(case=instanced_scenes(max_rays=1), params=BUILD)
def test_stats_identities(case, params):
    trees = [kdcast.KdTree(v, t) for v, t in case["meshes"]]
    tree = kdcast.InstanceTree(trees, case["instance_mesh"], case["matrices"], **params)
    s = tree.stats
    assert s["instances"] == len(case["instance_mesh"]) == tree.instance_count
    assert s["meshes"] == len(trees)
    assert s["unique_triangles"] == sum(len(t) for _, t in case["meshes"])
    assert s["instanced_triangles"] == sum(len(case["meshes"][k][1]) for k in case["instance_mesh"])
    assert s["instanced_triangles"] == len(case["corners"])
    # A binary tree: every interior node has two children.
    assert s["nodes"] == 2 * s["leaves"] - 1
    assert 0 <= s["empty_leaves"] <= s["leaves"]
    lower, upper = tree.world_boxes()
    boxed = int(np.sum(np.all(lower <= upper, axis=1)))
    assert s["references"] >= boxed
    leaves = [x for x in tree.leaf_instances() if x is not None]
    assert len(leaves) == s["leaves"] and sum(len(x) for x in leaves) == s["references"]
    assert set(np.concatenate(leaves).tolist() if leaves else []) == set(np.flatnonzero(np.all(lower <= upper, axis=1)).tolist())
    depth = tree.boxes()[2]
    leaf_depths = depth[tree.leaf_mask()]
    assert s["min_depth"] == leaf_depths.min() and s["max_depth"] == leaf_depths.max()
    limit = params["max_depth"] if params["max_depth"] is not None else kdcast.KdTree.default_max_depth(len(case["instance_mesh"]))
    assert s["max_depth"] <= limit
    assert s["sah_cost"] >= 0 and s["build_seconds"] >= 0
    # Every mesh tree counted once, plus the top level and the instances.
    assert s["memory_bytes"] >= sum(t.stats["memory_bytes"] for t in trees) + 8 * s["nodes"] + 96 * s["instances"]
    again = kdcast.InstanceTree(trees + trees, case["instance_mesh"], case["matrices"], **params).stats
    assert again["unique_triangles"] == s["unique_triangles"], "the same KdTree given twice is stored once"
    assert again["meshes"] == 2 * s["meshes"]


@given(case=instanced_scenes(max_rays=1))
def test_world_boxes_hold_the_instances_triangles_and_the_top_level_holds_them(case):
    tree = build(case)
    lower, upper = tree.world_boxes()
    for i, k in enumerate(case["instance_mesh"]):
        tri = case["corners"][case["first"][i]:case["first"][i + 1]].reshape(-1, 3)
        if len(tri):
            assert np.all(tri >= lower[i]) and np.all(tri <= upper[i]), f"instance {i}'s box misses its triangles"
    box_lo, box_hi, depth = tree.boxes()
    assert depth[0] == 0
    root_lo, root_hi = np.array(tree.bounds[0]), np.array(tree.bounds[1])
    np.testing.assert_array_equal(box_lo[0], root_lo)
    np.testing.assert_array_equal(box_hi[0], root_hi)
    assert np.all(box_lo >= root_lo) and np.all(box_hi <= root_hi)
    boxed = np.all(lower <= upper, axis=1)
    if boxed.any():
        assert np.all(lower[boxed] >= root_lo) and np.all(upper[boxed] <= root_hi)


def test_rotated_instance_boxes_are_tighter_than_the_mapped_mesh_box():
    """World boxes come from each mesh tree's cover boxes, not only from the mesh's box mapped to
    world space: a rotated sphere's box stays near the sphere's."""
    v, t = geometry.icosphere(3)
    rng = np.random.default_rng(4)
    m = np.eye(4)
    m[:3, :3] = geometry.random_rotation(rng)
    tree = kdcast.InstanceTree([kdcast.KdTree(v, t)], [0], m[None])
    lower, upper = tree.world_boxes()
    mapped_half = np.abs(m[:3, :3]).sum(axis=1)  # the unit cube's box, rotated
    assert np.all(upper[0] - lower[0] < 0.9 * 2 * mapped_half)  # about 0.85 at cover_depth 6
    assert np.all(upper[0] - lower[0] >= 2 * 0.99)


# ----------------------------------------------------------------------------------------------
# Threads.

def test_threads_give_the_same_hits_and_the_same_tree():
    rng = np.random.default_rng(8)
    meshes = [geometry.icosphere(2), geometry.torus(12, 6)]
    instance_mesh, matrices = instancing.random_scene(rng, meshes, 3000, instancing.TRANSFORM_KINDS, 40.0)
    corners, _ = instancing.world_corners(meshes, instance_mesh, matrices)
    origins, directions, _ = instancing.aimed_rays(rng, corners, 20000, (0, 0, 0), 60.0)
    trees = [kdcast.KdTree(*m) for m in meshes]
    one = kdcast.InstanceTree(trees, instance_mesh, matrices, threads=1)
    two = kdcast.InstanceTree(trees, instance_mesh, matrices, threads=2)
    same_tree(one, two)
    a = one.intersect(origins, directions, threads=1)
    for b in (one.intersect(origins, directions, threads=2), one.intersect(origins, directions)):
        for name in ("t", "triangle", "instance", "u", "v"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    t_max = np.where(np.isfinite(a.t), a.t * 0.5, 5.0).astype(np.float32)
    np.testing.assert_array_equal(one.occluded(origins, directions, t_max, threads=1),
                                  one.occluded(origins, directions, t_max, threads=2))
