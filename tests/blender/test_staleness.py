"""A scene change marks the session's results out of date (scene_changes.py), the next action
rebuilds, kdcast's own changes (a picked face's selection, its overlays) do not count, and Write
Report never writes the statistics of a scene that is gone."""

import json

import bpy

import scenes


def built(addon):
    floor = scenes.grid("Floor", cells=4)
    block = scenes.cube("Block", size=1.0, location=(1.5, 1.5, 0.5))
    scenes.update()
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    scenes.update()
    assert addon.session.state().out_of_date is None
    return floor, block


def test_moving_an_object_marks_the_tree_out_of_date_and_the_next_action_rebuilds(addon):
    _, block = built(addon)
    tree = addon.session.state().tree
    block.location.x += 1.0
    scenes.update()
    state = addon.session.state()
    assert state.out_of_date and "Block" in state.out_of_date
    assert addon.status.out_of_date(bpy.context) == state.out_of_date
    # The next action (a pick) rebuilds over the moved block and hits it where it is now.
    assert bpy.ops.kdcast.select_triangle(origin=(2.5, 1.5, 5.0),
                                          direction=(0.0, 0.0, -1.0)) == {"FINISHED"}
    state = addon.session.state()
    assert state.tree is not tree and state.out_of_date is None
    assert state.last_pick["object"] == "Block"


def test_deleting_and_adding_objects_mark_it_out_of_date(addon):
    floor, _ = built(addon)
    scenes.uv_sphere("Ball", location=(-1.0, -1.0, 0.5))
    scenes.update()
    assert "Ball" in addon.session.state().out_of_date
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    assert addon.session.state().out_of_date is None
    bpy.data.objects.remove(floor)
    scenes.update()
    assert "Floor" in addon.session.state().out_of_date


def test_hiding_an_object_marks_it_out_of_date(addon):
    floor, _ = built(addon)
    floor.hide_set(True)
    scenes.update()
    assert "Floor" in addon.session.state().out_of_date


def test_selection_and_kdcast_own_results_do_not(addon):
    floor, block = built(addon)
    assert bpy.ops.kdcast.select_triangle(origin=(1.6, 1.4, 5.0),
                                          direction=(0.0, 0.0, -1.0)) == {"FINISHED"}
    scenes.update()
    floor.select_set(True)
    bpy.context.view_layer.objects.active = floor
    scenes.update()
    assert bpy.ops.kdcast.show_boxes() == {"FINISHED"}
    scenes.update()
    state = addon.session.state()
    assert state.out_of_date is None and state.last_pick["object"] == "Block"


def test_build_settings_changed_show_as_out_of_date(addon):
    built(addon)
    bpy.context.scene.kdcast.traversal_cost *= 2.0
    assert addon.status.out_of_date(bpy.context) == "the build settings changed"


def test_clear_pick_removes_the_highlight(addon):
    built(addon)
    bpy.ops.kdcast.select_triangle(origin=(1.6, 1.4, 5.0), direction=(0.0, 0.0, -1.0))
    assert bpy.data.objects.get(addon.pick.PICK_OVERLAY) is not None
    assert bpy.ops.kdcast.clear_pick() == {"FINISHED"}
    assert bpy.data.objects.get(addon.pick.PICK_OVERLAY) is None
    assert addon.session.state().last_pick is None


def test_report_after_the_scene_changed_is_of_the_scene_now(addon, tmp_path):
    floor, block = built(addon)
    before = addon.session.state().stats["triangles"]
    bpy.data.objects.remove(block)
    scenes.update()
    path = tmp_path / "changed.json"
    assert bpy.ops.kdcast.write_report(json_path=str(path)) == {"FINISHED"}
    assert json.loads(path.read_text())["triangles"] == before - 12  # rebuilt without the block
    bpy.data.objects.remove(floor)
    scenes.update()
    path = tmp_path / "empty.json"
    assert bpy.ops.kdcast.write_report(json_path=str(path)) == {"FINISHED"}
    assert json.loads(path.read_text())["triangles"] is None  # not the deleted scene's
    assert addon.session.state().tree is None
