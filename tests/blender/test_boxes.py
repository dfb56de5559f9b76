"""Bounding boxes: one wire box per tree node, each scaled 0.99^depth about its centre."""

import bpy
import numpy as np
import pytest

import scenes


def box_objects():
    coll = bpy.data.collections.get("kdcast Boxes")
    return sorted(coll.objects, key=lambda o: o.name) if coll else []


def drawn_boxes(obj):
    """(lower, upper) of every box in a boxes object, from its 8 corner vertices."""
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    corners = co.reshape(-1, 8, 3).astype(np.float64)
    return corners.min(axis=1), corners.max(axis=1)


@pytest.fixture
def built(addon):
    objects = scenes.the_scene()
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    return objects


def test_every_node_drawn_shrunk_by_depth(addon, built):
    before = scenes.snapshot(built["box"])
    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    state = addon.session.state()
    lower, upper, depth = (np.asarray(a) for a in state.tree.boxes())
    objects = box_objects()
    assert len(objects) == len(np.unique(depth))  # one object per depth, not one per box
    assert sum(len(o.data.vertices) // 8 for o in objects) == state.stats["nodes"]
    assert sum(len(o.data.edges) for o in objects) == 12 * state.stats["nodes"]
    for obj in objects:
        level = obj["kdcast_depth"]
        nodes = np.flatnonzero(depth == level)
        drawn_lower, drawn_upper = drawn_boxes(obj)
        np.testing.assert_allclose(0.5 * (drawn_lower + drawn_upper),
                                   0.5 * (lower[nodes] + upper[nodes]), atol=1e-5)
        np.testing.assert_allclose(drawn_upper - drawn_lower,
                                   0.99 ** level * (upper[nodes] - lower[nodes]),
                                   rtol=1e-5, atol=1e-6)
        assert obj.hide_render and len(obj.data.polygons) == 0
        # The 12 edges of each box join two of its own corners that differ on one axis.
        edges = np.empty(len(obj.data.edges) * 2, np.int32)
        obj.data.edges.foreach_get("vertices", edges)
        edges = edges.reshape(-1, 2)
        assert np.all(edges[:, 0] // 8 == edges[:, 1] // 8)
        np.testing.assert_array_equal(np.bincount(edges[:, 0] // 8), 12)
        co = np.empty(len(obj.data.vertices) * 3, np.float32)
        obj.data.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3)
        differs = np.abs(co[edges[:, 0]] - co[edges[:, 1]]) > 0
        np.testing.assert_array_equal(differs.sum(axis=1), 1)
    np.testing.assert_array_equal(scenes.snapshot(built["box"])[0], before[0])


def test_depth_range_and_leaves_only(addon, built):
    settings = bpy.context.scene.kdcast
    state = addon.session.state()
    _, _, depth = (np.asarray(a) for a in state.tree.boxes())
    settings.box_min_depth, settings.box_max_depth = 1, 3
    bpy.ops.kdcast.show_boxes()
    assert sum(len(o.data.vertices) // 8 for o in box_objects()) == \
        int(np.count_nonzero((depth >= 1) & (depth <= 3)))
    assert {o["kdcast_depth"] for o in box_objects()} <= {1, 2, 3}
    settings.box_min_depth, settings.box_max_depth = 0, 64
    settings.boxes_leaves_only = True
    bpy.ops.kdcast.show_boxes()
    assert sum(len(o.data.vertices) // 8 for o in box_objects()) == state.stats["leaves"]


def test_show_replaces_and_clear_removes_everything(addon, built):
    meshes = len(bpy.data.meshes)
    bpy.ops.kdcast.show_boxes()
    count = len(box_objects())
    bpy.ops.kdcast.show_boxes()
    assert len(box_objects()) == count
    assert bpy.ops.kdcast.clear_boxes() == {"FINISHED"}
    assert "kdcast Boxes" not in bpy.data.collections
    assert len(bpy.data.meshes) == meshes
    assert not [o for o in bpy.data.objects if o.name.startswith("kdcast Boxes")]


def test_boxes_are_not_part_of_the_next_export(addon, built):
    bpy.ops.kdcast.show_boxes()
    triangles = addon.session.state().stats["triangles"]
    bpy.ops.kdcast.build_tree()
    assert addon.session.state().stats["triangles"] == triangles


def test_inverted_depth_range_is_a_clear_error(addon, built):
    settings = bpy.context.scene.kdcast
    settings.box_min_depth, settings.box_max_depth = 5, 2
    with pytest.raises(RuntimeError, match="Min Depth"):
        bpy.ops.kdcast.show_boxes()


def test_boxes_without_meshes_is_a_clear_error(addon):
    scenes.camera()
    with pytest.raises(RuntimeError, match="no visible mesh triangles"):
        bpy.ops.kdcast.show_boxes()


def test_box_edges_are_loose_so_blender_draws_them(addon, built):
    """Blender 3.4 draws a face-less edge only with the loose flag (4.x derives it itself)."""
    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    for obj in box_objects():
        loose = np.zeros(len(obj.data.edges), bool)
        obj.data.edges.foreach_get("is_loose", loose)
        assert loose.all(), obj.name

