"""Panels: 3D Viewport > Sidebar > "Kd-tree"."""

import textwrap

import bpy

from . import collisions, cost_legend, cost_view, native, session, status
from .build_params import FIXED


def _wrapped(layout, text, icon="NONE", width=42):
    for i, line in enumerate(textwrap.wrap(text, width) or [""]):
        layout.label(text=line, icon=icon if i == 0 else "BLANK1")


def _fmt(value, spec="{:.3g}"):
    return "—" if value is None else spec.format(value)


def _mode_and_number(layout, settings, mode, number):
    """A mode (Automatic / Fixed) and the number it uses when Fixed."""
    layout.prop(settings, mode, expand=True)
    row = layout.row()
    row.active = getattr(settings, mode) == FIXED
    row.prop(settings, number)


class _KdtreePanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Kd-tree"


class KDCAST_PT_main(_KdtreePanel, bpy.types.Panel):
    bl_idname = "KDCAST_PT_main"
    bl_label = "Kd-tree"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        problem = native.error()
        if problem:
            box = layout.box()
            _wrapped(box, problem, icon="ERROR")
            return
        layout.prop(settings, "preset")
        layout.operator("kdcast.build_tree", icon="OUTLINER_DATA_LATTICE")
        current = status.draw(layout, context)  # build progress, out-of-date warning
        stats = session.state().stats
        if stats:
            col = layout.column(align=True)
            col.active = current
            col.label(text="{} triangles".format(stats.get("triangles")))
            col.label(text="{} nodes, {} leaves".format(stats.get("nodes"), stats.get("leaves")))
            col.label(text="Depth {} – {}".format(stats.get("min_depth"), stats.get("max_depth")))
            col.label(text="Built in {} s".format(_fmt(stats.get("build_seconds"))))
        else:
            layout.label(text="No tree built yet", icon="INFO")
        _mode_and_number(layout, settings, "threads_mode", "threads")


class _NeedsNative(_KdtreePanel):
    """Sub-panels appear only when the native module loads (the main panel says why not)."""

    @classmethod
    def poll(cls, context):
        return native.load() is not None


class KDCAST_PT_build_settings(_NeedsNative, bpy.types.Panel):
    bl_label = "Build Settings"
    bl_parent_id = "KDCAST_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.scene.kdcast
        for name in ("traversal_cost", "intersection_cost", "empty_bonus"):
            layout.prop(settings, name)
        _mode_and_number(layout, settings, "max_depth_mode", "max_depth")
        for name in ("clip", "leaf_size"):
            layout.prop(settings, name)


class KDCAST_PT_preview(_NeedsNative, bpy.types.Panel):
    bl_label = "Ray-cast Preview"
    bl_parent_id = "KDCAST_PT_main"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        state = session.state()
        col = layout.column()
        col.use_property_split = True
        col.prop(settings, "view")
        col.prop(settings, "shading")
        col.prop(settings, "smooth_normals")
        sub = col.column(align=True)
        sub.prop(settings, "resolution_x", text="Resolution X")
        sub.prop(settings, "resolution_y", text="Y")
        col.prop(settings, "resolution_scale")
        col.prop(settings, "region_size")
        col.prop(settings, "accelerator")
        col.prop(settings, "intersector")
        col.prop(settings, "shadow_offset")
        if state.render_progress is not None:
            if hasattr(layout, "progress"):  # Blender 4.0+
                layout.progress(factor=state.render_progress, text="Rendering… (Esc cancels)")
            else:
                layout.label(text="Rendering {:.0f} %… (Esc cancels)".format(
                    100 * state.render_progress), icon="RENDER_ANIMATION")
        else:
            layout.operator("kdcast.render_preview", icon="RENDER_STILL")
        if state.pixels:
            col = layout.column(align=True)
            col.active = status.is_current(context)
            col.label(text="{} pixels".format(state.pixels))
            col.label(text="Kd-tree: {} FPS".format(_fmt(state.fps_kdtree)))
            col.label(text="Linear list: {} FPS".format(_fmt(state.fps_brute)))


def _explained(layout, text, topic):
    """A number the user can hover for what it means (cost_view.EXPLANATIONS[topic])."""
    layout.operator("kdcast.explain_cost", text=text, emboss=False).topic = topic


class KDCAST_PT_cost_view(_NeedsNative, bpy.types.Panel):
    """Shading: Cost. The counter and its colour scale, then the last cost render's legend, its
    numbers per pixel and the SAH cost predicted next to the one measured."""
    bl_label = "Cost View"
    bl_parent_id = "KDCAST_PT_preview"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.scene.kdcast.shading == "COST"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        col = layout.column()
        col.use_property_split = True
        col.prop(settings, "cost_counter")
        _mode_and_number(col, settings, "cost_range_mode", "cost_range_top")
        cost = session.state().cost
        if not cost:
            layout.label(text="Render the preview to see the costs", icon="INFO")
            return
        number = cost_view.number
        low, high = cost["range"]
        box = layout.box()
        box.label(text="{} per pixel".format(cost_view.COUNTER_TEXTS[cost["counter"]][0]))
        legend = box.row(align=True)
        legend.alignment = "CENTER"
        _explained(legend, number(low), "legend")
        for icon in cost_legend.icon_ids():
            legend.label(text="", icon_value=icon)
        _explained(legend, number(high), "legend")
        row = box.row(align=True)
        _explained(row, "Mean {}".format(number(cost["mean"])), "mean")
        _explained(row, "99th pct {}".format(number(cost["p99"])), "p99")
        col = box.column(align=True)
        col.label(text="SAH cost of a camera ray")
        row = col.row(align=True)
        _explained(row, "Predicted {}".format(number(cost["sah_predicted"])), "predicted")
        _explained(row, "Measured {}".format(number(cost["sah_measured"])), "measured")


class KDCAST_PT_boxes(_NeedsNative, bpy.types.Panel):
    bl_label = "Bounding Boxes"
    bl_parent_id = "KDCAST_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        row = layout.row(align=True)
        row.prop(settings, "box_min_depth")
        row.prop(settings, "box_max_depth")
        layout.prop(settings, "boxes_leaves_only")
        row = layout.row(align=True)
        row.operator("kdcast.show_boxes", icon="MESH_CUBE")
        row.operator("kdcast.clear_boxes", icon="X", text="Clear")


class KDCAST_PT_interact(_NeedsNative, bpy.types.Panel):
    bl_label = "Pick and Collide"
    bl_parent_id = "KDCAST_PT_main"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        state = session.state()
        row = layout.row(align=True)
        row.operator("kdcast.select_triangle", icon="EYEDROPPER")
        row.operator("kdcast.clear_pick", icon="X", text="")
        pick = state.last_pick
        if pick:
            layout.label(text="{} · polygon {} · {:.4g}".format(
                pick["instancer"] or pick["object"], pick["polygon"], pick["distance"]))
        row = layout.row(align=True)
        row.operator("kdcast.detect_collisions", icon="MOD_PHYSICS")
        row.prop(settings, "collision_live", toggle=True, icon="PLAY")
        row.operator("kdcast.clear_collisions", icon="X", text="")
        hit = state.last_collision
        if hit:
            if hit.get("error"):
                _wrapped(layout, hit["error"], icon="ERROR")
            else:
                layout.label(text=collisions.summary(hit))


class KDCAST_PT_report(_NeedsNative, bpy.types.Panel):
    bl_label = "Report"
    bl_parent_id = "KDCAST_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        layout.prop(settings, "report_json_path")
        layout.prop(settings, "report_markdown_path")
        layout.operator("kdcast.write_report", icon="TEXT")


CLASSES = (KDCAST_PT_main, KDCAST_PT_build_settings, KDCAST_PT_preview, KDCAST_PT_cost_view,
           KDCAST_PT_boxes, KDCAST_PT_interact, KDCAST_PT_report)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
