"""SceneArrays: the exported scene's geometry comparisons that decide whether a tree is reused."""

import numpy as np
from hypothesis import given, settings, strategies as st

from kdcast_addon.scene_arrays import ExportedObject, SceneArrays


def scene(counts, seed=0, names=None):
    """One plain object per entry of ``counts`` (its triangle count), each with its own vertices."""
    rng = np.random.default_rng(seed)
    vertices, triangles, objects, offset, first = [], [], [], 0, 0
    for i, count in enumerate(counts):
        v = rng.uniform(-1, 1, (count + 2, 3)).astype(np.float32)
        t = np.stack([np.arange(count), np.arange(count) + 1, np.arange(count) + 2], 1) + offset
        vertices.append(v)
        triangles.append(t.astype(np.int32))
        objects.append(ExportedObject((names or {}).get(i, "Object{}".format(i)), None, first,
                                      count, count))
        offset += len(v)
        first += count
    total = sum(counts)
    owner = np.repeat(np.arange(len(counts), dtype=np.int32), counts)
    return SceneArrays(np.concatenate(vertices), np.concatenate(triangles), owner,
                       np.concatenate([np.arange(c, dtype=np.int32) for c in counts]),
                       np.zeros(total, np.int32), np.zeros((1, 3), np.float32),
                       np.zeros((1, 3), np.float32), np.zeros(1, np.float32), None, objects)


def moved(arrays, index, by):
    """A copy with object ``index``'s vertices shifted."""
    vertices = arrays.vertices.copy()
    used = np.unique(arrays.triangles[arrays.triangle_object == index])
    vertices[used] += by
    return SceneArrays(vertices, arrays.triangles.copy(), *[getattr(arrays, f) for f in (
        "triangle_object", "triangle_polygon", "triangle_material", "material_diffuse",
        "material_specular", "material_roughness", "vertex_normals", "objects")])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(1, 6), min_size=1, max_size=5), st.data())
def test_only_the_moved_object_differs(counts, data):
    a = scene(counts)
    index = data.draw(st.integers(0, len(counts) - 1))
    b = moved(a, index, np.float32(0.25))
    assert a.same_geometry(scene(counts)) and not a.same_geometry(b)
    name = a.objects[index].name
    assert b.same_geometry_except(a, name)
    others = [o.name for o in a.objects if o.name != name]
    assert all(not b.same_geometry_except(a, other) for other in others)


def test_another_layout_is_never_the_same():
    a, b = scene([3, 4]), scene([4, 3])
    assert not a.same_geometry(b) and not a.same_geometry_except(b, "Object0")
    assert not a.same_geometry(None) and not a.same_geometry_except(None, "Object0")


def test_triangles_of_and_locate():
    a = scene([2, 3, 1])
    np.testing.assert_array_equal(a.triangles_of("Object1"), [2, 3, 4])
    assert a.triangles_of("Missing").size == 0
    obj, polygon = a.locate(4)
    assert obj.name == "Object1" and polygon == 2
