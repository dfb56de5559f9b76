"""Build tree: the session's tree is the one kdcast builds from the exported arrays."""

import bpy
import pytest

import scenes


def test_build_tree_statistics_match_a_direct_build(addon, kdcast):
    objects = scenes.the_scene()
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    state = addon.session.state()
    expected_triangles = sum(len(scenes.evaluated_triangles(objects[name])[0])
                             for name in ("floor", "box", "ball"))
    assert state.stats["triangles"] == expected_triangles == state.arrays.triangle_count
    direct = kdcast.KdTree(state.arrays.vertices, state.arrays.triangles).stats
    for key in ("triangles", "nodes", "leaves", "min_depth", "max_depth", "references"):
        assert state.stats[key] == direct[key], key
    assert state.stats["nodes"] > 1 and state.stats["build_seconds"] >= 0


def test_build_settings_reach_the_builder(addon, kdcast):
    scenes.the_scene()
    settings = bpy.context.scene.kdcast
    settings.max_depth = 2
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    assert addon.session.state().stats["max_depth"] <= 2


def test_unchanged_scene_reuses_the_tree_and_a_moved_object_rebuilds_it(addon):
    objects = scenes.the_scene()
    bpy.ops.kdcast.build_tree()
    state = addon.session.state()
    tree = state.tree
    from kdcast_blender.scene_tree import current
    assert current(bpy.context).tree is tree
    objects["box"].location.x += 0.5
    scenes.update()
    assert current(bpy.context).tree is not tree


@pytest.mark.parametrize("setup", ["empty", "camera_and_light", "only_hidden_mesh"])
def test_nothing_to_build_is_a_clear_error(addon, setup):
    if setup != "empty":
        scenes.camera()
        scenes.point_light()
    if setup == "only_hidden_mesh":
        scenes.cube().hide_render = True
    with pytest.raises(RuntimeError, match="no visible mesh triangles"):
        bpy.ops.kdcast.build_tree()
    assert addon.session.state().tree is None


def test_nan_vertex_is_reported_with_the_object_name(addon):
    broken = scenes.cube("Broken")
    broken.data.vertices[2].co.z = float("nan")
    with pytest.raises(RuntimeError, match="Object 'Broken' has a non-finite"):
        bpy.ops.kdcast.build_tree()
