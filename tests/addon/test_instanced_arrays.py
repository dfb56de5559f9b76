"""InstancedArrays: unique meshes and instances, flattened like the plain export, split by
material for kdcast.InstanceTree, and every InstanceTree hit mapped back to the flattened
scene's triangle (checked against the linear list over the flattened soup)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from kdcast_addon.instanced_arrays import InstancedArrays, MeshArrays, is_invertible
from kdcast_addon.scene_arrays import ExportedObject
from kdcast_addon.tree_build import TreeBuild

ARGUMENTS = dict(traversal_cost=15.0, intersection_cost=20.0, empty_bonus=0.8, max_depth=None,
                 clip=True, leaf_size=1, threads=1)


def random_mesh(rng, triangles, slots):
    positions = rng.uniform(-1, 1, (triangles + 2, 3)).astype(np.float32)
    tris = np.stack([np.arange(triangles), np.arange(triangles) + 1, np.arange(triangles) + 2], 1)
    return MeshArrays(positions, tris.astype(np.int32), np.arange(triangles, dtype=np.int32),
                      rng.integers(0, slots, triangles).astype(np.int32),
                      rng.normal(size=(triangles + 2, 3)).astype(np.float32), triangles)


def random_matrix(rng, far=0.0):
    linear = rng.uniform(-1, 1, (3, 3)) + np.eye(3) * 1.5
    if rng.random() < 0.3:
        linear[:, 0] *= -1  # mirrored
    m = np.eye(4)
    m[:3, :3] = linear
    m[:3, 3] = rng.uniform(-4, 4, 3) + far
    return m


def instanced(seed, meshes=3, instances=7, slots=3):
    rng = np.random.default_rng(seed)
    mesh_list = [random_mesh(rng, int(rng.integers(1, 12)), slots) for _ in range(meshes)]
    instance_mesh = rng.integers(0, meshes, instances).astype(np.int32)
    matrices = np.stack([random_matrix(rng) for _ in range(instances)])
    objects, first = [], 0
    for i, m in enumerate(instance_mesh):
        count = len(mesh_list[m].triangles)
        objects.append(ExportedObject("Object{}".format(i), "Scatter", first, count, count))
        first += count
    materials = 2 * slots
    slot_entries = [rng.integers(0, materials, slots).astype(np.int32) for _ in range(instances)]
    return InstancedArrays(mesh_list, instance_mesh, matrices, slot_entries, objects,
                           rng.uniform(0, 1, (materials, 3)).astype(np.float32),
                           rng.uniform(0, 1, (materials, 3)).astype(np.float32),
                           np.full(materials, 10.0, np.float32), smooth_normals=True)


def test_counts_and_flatten():
    arrays = instanced(1)
    flat = arrays.flatten()
    assert flat.triangle_count == arrays.triangle_count
    assert arrays.unique_triangles == sum(len(m.triangles) for m in arrays.meshes)
    for i, obj in enumerate(flat.objects):
        mesh = arrays.meshes[arrays.instance_mesh[i]]
        corners = flat.vertices[flat.triangles[obj.triangle_range]]
        np.testing.assert_allclose(corners, arrays.world_triangles(i, range(len(mesh.triangles))),
                                   atol=1e-6)
        np.testing.assert_array_equal(flat.triangle_material[obj.triangle_range],
                                      arrays.instance_slots[i][mesh.material_slots])
    np.testing.assert_allclose(np.linalg.norm(flat.vertex_normals, axis=1), 1.0, atol=1e-5)


def test_material_parts_cover_each_mesh_once():
    arrays = instanced(2)
    native = arrays.native
    for m, mesh in enumerate(arrays.meshes):
        parts = [p for p in range(len(native.part_mesh)) if native.part_mesh[p] == m]
        covered = np.concatenate([np.arange(len(mesh.triangles)) if native.part_triangles[p] is None
                                  else native.part_triangles[p] for p in parts])
        assert sorted(covered.tolist()) == list(range(len(mesh.triangles)))
    # Each native instance has its part's one material.
    for n, (part, source) in enumerate(zip(native.instance_part, native.instance_source)):
        subset = native.part_triangles[part]
        mesh = arrays.meshes[native.part_mesh[part]]
        slots = mesh.material_slots if subset is None else mesh.material_slots[subset]
        assert len(set(slots.tolist())) == 1
        assert native.instance_material[n] == arrays.instance_slots[source][slots[0]]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_instance_tree_hits_are_the_flattened_scenes(kdcast, seed):
    arrays = instanced(seed)
    tree, _ = TreeBuild(kdcast, arrays, ARGUMENTS, "Scene").run()
    flat = arrays.flatten()
    brute = kdcast.BruteForce(flat.vertices, flat.triangles)
    rng = np.random.default_rng(seed)
    origins = rng.uniform(-8, 8, (400, 3)).astype(np.float32)
    targets = flat.vertices[flat.triangles[rng.integers(0, flat.triangle_count, 400)]].mean(axis=1)
    directions = (targets - origins).astype(np.float32)
    hits, expected = tree.intersect(origins, directions), brute.intersect(origins, directions)
    # Equal but where a ray grazes an edge: the instance rounds its own transformed ray, the
    # flattened soup its own rounded world corners (docs/design.md, "Two-level trees").
    close = np.isclose(hits.t, expected.t, rtol=1e-4, atol=1e-5) | (np.isinf(hits.t) & np.isinf(expected.t))
    assert close.mean() >= 0.99, np.flatnonzero(~close)
    found = np.flatnonzero(np.isfinite(hits.t) & close)
    same = 0
    for r in found:
        exported, polygon, mesh_triangle, source = arrays.locate(hits.instance[r], hits.triangle[r])
        flattened_index = exported.first_triangle + mesh_triangle
        assert flat.objects[flat.triangle_object[flattened_index]] is exported or \
            flat.objects[flat.triangle_object[flattened_index]].name == exported.name
        same += flattened_index == expected.triangle[r]
    assert same >= 0.98 * len(found)  # the rest: ties between triangles at the same t


def test_only_moved_and_same_geometry():
    a, b = instanced(3), instanced(3)
    assert a.same_geometry(b) and not a.only_moved(b)
    b.instance_matrix = b.instance_matrix.copy()
    b.instance_matrix[2, 0, 3] += 1.0
    assert not a.same_geometry(b) and a.only_moved(b)
    b.meshes[0].positions = b.meshes[0].positions + 0.5
    assert not a.same_geometry(b) and not a.only_moved(b)
    assert not a.same_geometry(None) and not a.only_moved(a.flatten())


def test_update_after_a_move_equals_a_fresh_build(kdcast):
    arrays = instanced(4)
    tree, _ = TreeBuild(kdcast, arrays, ARGUMENTS, "Scene").run()
    moved = instanced(4)
    moved.instance_matrix = moved.instance_matrix + np.pad(np.ones((7, 3, 1)), ((0, 0), (0, 1), (3, 0)))
    build = TreeBuild(kdcast, moved, ARGUMENTS, "Scene")
    build.moved_tree = tree
    updated, _ = build.run()
    fresh, _ = TreeBuild(kdcast, moved, ARGUMENTS, "Scene").run()
    assert updated is tree
    rng = np.random.default_rng(0)
    origins = rng.uniform(-8, 8, (300, 3)).astype(np.float32)
    directions = rng.normal(size=(300, 3)).astype(np.float32)
    a, b = updated.intersect(origins, directions), fresh.intersect(origins, directions)
    np.testing.assert_array_equal(a.instance, b.instance)
    np.testing.assert_array_equal(a.t, b.t)


@pytest.mark.parametrize("scale, invertible", [((1, 1, 1), True), ((1, 1, 0), False),
                                                ((1e-3, 1e-3, 1e-3), True), ((-1, 2, 1), True)])
def test_is_invertible(scale, invertible):
    assert is_invertible(np.diag([*scale, 1.0])) == invertible


def test_a_transform_the_tree_refuses_names_its_object(kdcast):
    arrays = instanced(5)
    arrays.instance_matrix = arrays.instance_matrix.copy()
    arrays.instance_matrix[4, 0, 3] = 5e12  # beyond what kdcast traces without overflow
    with pytest.raises(ValueError, match=r"Object 'Object4' \(an instance made by 'Scatter'\) "
                                         r"cannot be traced: instance_matrix\[\d+\] moves mesh"):
        TreeBuild(kdcast, arrays, ARGUMENTS, "Scene").run()
