"""Select triangle: the ray's front-most face is selected and reported."""

import bpy
import numpy as np
import pytest

import scenes


def polygon_containing(obj, x, y):
    """Index of the floor-grid polygon whose footprint contains (x, y) (world = local here)."""
    mesh = obj.data
    for polygon in mesh.polygons:
        xs = [mesh.vertices[v].co.x for v in polygon.vertices]
        ys = [mesh.vertices[v].co.y for v in polygon.vertices]
        if min(xs) < x < max(xs) and min(ys) < y < max(ys):
            return polygon.index
    raise AssertionError("no polygon under ({}, {})".format(x, y))


def top_face(obj):
    mesh = obj.data
    return max(mesh.polygons, key=lambda p: p.center.z).index


@pytest.fixture
def stage(addon):
    floor = scenes.grid("Floor", cells=4)
    block = scenes.cube("Block", size=1.0, location=(1.5, 1.5, 0.5))
    scenes.update()
    return floor, block


def selected_polygons(obj):
    flags = np.empty(len(obj.data.polygons), bool)
    obj.data.polygons.foreach_get("select", flags)
    return list(np.flatnonzero(flags))


def test_pick_floor_face(addon, stage):
    floor, block = stage
    assert bpy.ops.kdcast.select_triangle(origin=(-0.7, 0.4, 5.0),
                                          direction=(0.0, 0.0, -2.0)) == {"FINISHED"}
    pick = addon.session.state().last_pick
    expected = polygon_containing(floor, -0.7, 0.4)
    assert (pick["object"], pick["polygon"]) == ("Floor", expected)
    assert pick["distance"] == pytest.approx(5.0, abs=1e-5)  # direction normalised
    assert bpy.context.view_layer.objects.active == floor
    assert floor.select_get() and not block.select_get()
    assert selected_polygons(floor) == [expected]
    assert selected_polygons(block) == []


def test_front_most_object_wins(addon, stage):
    floor, block = stage
    bpy.ops.kdcast.select_triangle(origin=(1.6, 1.4, 5.0), direction=(0.0, 0.0, -1.0))
    pick = addon.session.state().last_pick
    assert (pick["object"], pick["polygon"]) == ("Block", top_face(block))
    assert pick["distance"] == pytest.approx(4.0, abs=1e-5)
    assert bpy.context.view_layer.objects.active == block
    assert selected_polygons(block) == [top_face(block)]
    overlay = bpy.data.objects["kdcast Picked Triangle"]
    assert len(overlay.data.polygons) == 1


def test_pick_only_changes_selection(addon, stage):
    floor, block = stage
    before = [scenes.snapshot(o) for o in stage]
    bpy.ops.kdcast.select_triangle(origin=(1.6, 1.4, 5.0), direction=(0.0, 0.0, -1.0))
    after = [scenes.snapshot(o) for o in stage]
    for (co_before, *counts_before), (co_after, *counts_after) in zip(before, after):
        np.testing.assert_array_equal(co_before, co_after)
        assert counts_before == counts_after


def test_miss_is_reported_and_cancelled(addon, stage):
    assert bpy.ops.kdcast.select_triangle(origin=(0.0, 0.0, 5.0),
                                          direction=(0.0, 0.0, 1.0)) == {"CANCELLED"}
    assert addon.session.state().last_pick is None


def test_zero_direction_is_a_clear_error(addon, stage):
    with pytest.raises(RuntimeError, match="zero length"):
        bpy.ops.kdcast.select_triangle(origin=(0.0, 0.0, 5.0))


def test_instance_selects_its_instancer(addon):
    source = bpy.data.collections.new("Source")
    scenes.cube("Piece", collection=source)
    empty = scenes.link(bpy.data.objects.new("Holder", None))
    empty.instance_type = "COLLECTION"
    empty.instance_collection = source
    empty.location = (3.0, 0.0, 0.0)
    scenes.update()
    assert bpy.ops.kdcast.select_triangle(origin=(3.0, 0.0, 5.0),
                                          direction=(0.0, 0.0, -1.0)) == {"FINISHED"}
    pick = addon.session.state().last_pick
    assert pick["instancer"] == "Holder" and not pick["face_selected"]
    assert bpy.context.view_layer.objects.active == empty


def test_invoke_with_a_ray_picks_headless(addon, stage):
    assert bpy.ops.kdcast.select_triangle("INVOKE_DEFAULT", origin=(1.6, 1.4, 5.0),
                                          direction=(0.0, 0.0, -1.0)) == {"FINISHED"}
    assert addon.session.state().last_pick["object"] == "Block"


def test_pick_in_edit_mode_selects_the_edit_mesh_face(addon, stage):
    floor, block = stage
    bpy.context.view_layer.objects.active = block
    block.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        assert bpy.ops.kdcast.select_triangle(origin=(1.6, 1.4, 5.0),
                                              direction=(0.0, 0.0, -1.0)) == {"FINISHED"}
        assert addon.session.state().last_pick["face_selected"]
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert selected_polygons(block) == [top_face(block)]
