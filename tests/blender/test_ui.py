"""Panels draw without errors, name real settings and operators, and show a missing native
module as a message (drawn into a recording layout: `blender -b` has no real UI)."""

import bpy

import scenes


class RecordingLayout:
    """Stands in for bpy.types.UILayout: records labels, checks props and operators exist."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False

    def _child(self, *args, **kwargs):
        return RecordingLayout(self.log)

    box = column = row = split = _child

    def label(self, text="", icon="NONE"):
        self.log.append(("label", text, icon))

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, name
        self.log.append(("prop", name))

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name) and \
            getattr(bpy.types, "KDCAST_OT_" + name, None) is not None, idname
        self.log.append(("operator", idname))

    def progress(self, factor=0.0, text=""):
        self.log.append(("progress", factor, text))


def draw_all(addon):
    log = []
    for panel in addon.ui.CLASSES:
        if hasattr(panel, "poll") and not panel.poll(bpy.context):
            continue
        panel.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), bpy.context)
    return log


def test_panels_draw_with_results(addon):
    scenes.the_scene()
    bpy.ops.kdcast.build_tree()
    bpy.ops.kdcast.select_triangle(origin=(0, 0, 10), direction=(0, 0, -1))
    log = draw_all(addon)
    operators = {entry[1] for entry in log if entry[0] == "operator"}
    assert {"kdcast.build_tree", "kdcast.render_preview", "kdcast.show_boxes",
            "kdcast.clear_boxes", "kdcast.select_triangle", "kdcast.detect_collisions",
            "kdcast.write_report"} <= operators
    labels = " ".join(entry[1] for entry in log if entry[0] == "label")
    assert "{:,} triangles".format(addon.session.state().stats["triangles"]) in labels


def test_missing_native_module_is_a_message_not_a_traceback(addon, monkeypatch):
    monkeypatch.setattr(addon.native, "_module", None)
    monkeypatch.setattr(addon.native, "_error", None)
    monkeypatch.setattr(addon.native, "_try_import",
                        lambda: (None, "The kdcast native module could not be loaded (test)"))
    log = draw_all(addon)
    errors = [entry for entry in log if entry[0] == "label" and entry[2] == "ERROR"]
    assert errors and errors[0][1].startswith("The kdcast native module")
    assert not [entry for entry in log if entry[0] == "operator"]
