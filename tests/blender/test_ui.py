"""Panels draw without errors, name real settings and operators, and show a missing native
module as a message (drawn into a recording layout: `blender -b` has no real UI)."""

import bpy

import scenes
from recording_layout import draw_panel


def draw_all(addon):
    log = []
    for panel in addon.ui.CLASSES:
        if hasattr(panel, "poll") and not panel.poll(bpy.context):
            continue
        draw_panel(panel, log)
    return log


def test_panels_draw_with_results(addon):
    scenes.the_scene()
    bpy.ops.kdcast.build_tree()
    bpy.ops.kdcast.select_triangle(origin=(0, 0, 10), direction=(0, 0, -1))
    log = draw_all(addon)
    operators = {entry["name"] for entry in log if entry["kind"] == "operator"}
    assert {"kdcast.build_tree", "kdcast.render_preview", "kdcast.show_boxes",
            "kdcast.clear_boxes", "kdcast.select_triangle", "kdcast.detect_collisions",
            "kdcast.write_report"} <= operators
    labels = " ".join(entry["text"] for entry in log if entry["kind"] == "label")
    assert "{:,} triangles".format(addon.session.state().stats["triangles"]) in labels


def test_missing_native_module_is_a_message_not_a_traceback(addon, monkeypatch):
    monkeypatch.setattr(addon.native, "_module", None)
    monkeypatch.setattr(addon.native, "_error", None)
    monkeypatch.setattr(addon.native, "_try_import",
                        lambda: (None, "The kdcast native module could not be loaded (test)"))
    log = draw_all(addon)
    errors = [entry for entry in log if entry["kind"] == "label" and entry["icon"] == "ERROR"]
    assert errors and errors[0]["text"].startswith("The kdcast native module")
    assert not [entry for entry in log if entry["kind"] == "operator"]
