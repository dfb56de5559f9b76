"""Unregister removes every class, property and handler; register brings them back."""

import bpy

import addon_loader

OPERATOR_TYPES = ("KDCAST_OT_build_tree", "KDCAST_OT_render_preview", "KDCAST_OT_show_boxes",
                  "KDCAST_OT_clear_boxes", "KDCAST_OT_select_triangle",
                  "KDCAST_OT_detect_collisions", "KDCAST_OT_write_report")


def kdcast_handlers():
    return [h for name in ("depsgraph_update_post", "load_post")
            for h in getattr(bpy.app.handlers, name)
            if getattr(h, "__module__", "").startswith("kdcast_blender")]


def test_unregister_removes_everything_and_register_restores(addon):
    bpy.context.scene.kdcast.collision_live = True
    assert kdcast_handlers()
    addon_loader.unload_addon()
    try:
        assert not hasattr(bpy.types.Scene, "kdcast")
        for name in OPERATOR_TYPES + ("KDCAST_PT_main", "KDCAST_PG_settings"):
            assert not hasattr(bpy.types, name), name
        assert kdcast_handlers() == []
    finally:
        addon_loader.load_addon()
    for name in OPERATOR_TYPES + ("KDCAST_PT_main",):
        assert hasattr(bpy.types, name), name
    assert bpy.context.scene.kdcast.shading == "SIMPLE"


def test_load_addon_is_idempotent(addon):
    assert addon_loader.load_addon() is addon


def test_operators_that_change_data_push_undo_steps(addon):
    # Undo itself needs a window's undo stack, which `blender -b` and the bpy wheel lack.
    for name in ("KDCAST_OT_show_boxes", "KDCAST_OT_clear_boxes", "KDCAST_OT_select_triangle",
                 "KDCAST_OT_detect_collisions", "KDCAST_OT_clear_collisions"):
        assert "UNDO" in getattr(bpy.types, name).bl_options, name
