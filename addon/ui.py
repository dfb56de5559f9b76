"""Panels: 3D Viewport > Sidebar > "Kd-tree".

One layout style throughout, Blender's own: every setting in a ``use_property_split`` column
(label on the left, value on the right, no animation decorators: nothing here is animated),
labels short enough for the sidebar's default width, groups of settings in sub-panels, and each
button below the settings it uses. Results are text below the button, with counts and times
written by readable (the Info line writes them the same way).
"""

import textwrap

import bpy

from . import collisions, cost_legend, cost_view, native, readable, render_job, session, status
from .build_params import FIXED
from .render_job import CUSTOM_SIZE

# Roughly the width of one character of the interface font at UI scale 1, and the margins a
# sidebar panel leaves around its text: how many characters a label line can hold.
_CHARACTER_PIXELS = 6.5
_PANEL_MARGINS = 40


def _line_length(context):
    region = getattr(context, "region", None)
    if region is None or region.type != "UI":
        return 36
    scale = context.preferences.system.ui_scale
    return max(16, int((region.width / scale - _PANEL_MARGINS) / _CHARACTER_PIXELS))


def _wrapped(layout, context, text, icon="NONE"):
    """``text`` as labels, wrapped to the sidebar's width so no line is cut."""
    column = layout.column(align=True)
    for i, line in enumerate(textwrap.wrap(text, _line_length(context)) or [""]):
        column.label(text=line, icon=icon if i == 0 else "BLANK1")


def _settings_column(layout):
    column = layout.column()
    column.use_property_split = True
    column.use_property_decorate = False
    return column


def _mode_and_number(layout, settings, mode, number):
    """A mode (Automatic / Fixed) and, greyed out unless Fixed, the number it uses."""
    layout.prop(settings, mode)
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
            _wrapped(layout.box(), context, problem, icon="ERROR")
            return
        column = _settings_column(layout)
        column.prop(settings, "preset")
        _mode_and_number(column, settings, "threads_mode", "threads")
        layout.operator("kdcast.build_tree", icon="OUTLINER_DATA_LATTICE")
        current = status.draw(layout, context)  # build progress, out-of-date warning
        stats = session.state().stats
        if stats:
            column = layout.column(align=True)
            column.active = current
            if stats.get("instances") is not None:
                column.label(text="{} instances of {} meshes".format(
                    readable.count(stats["instances"]), readable.count(stats["meshes"])))
                column.label(text="{} triangles shown".format(
                    readable.count(stats.get("triangles"))))
                column.label(text="{} stored".format(readable.count(stats.get("unique_triangles"))))
            else:
                column.label(text="{} triangles".format(readable.count(stats.get("triangles"))))
            column.label(text="{} nodes, {} leaves".format(readable.count(stats.get("nodes")),
                                                           readable.count(stats.get("leaves"))))
            column.label(text="Depth {} – {}".format(stats.get("min_depth"),
                                                     stats.get("max_depth")))
            column.label(text="Built in {}".format(readable.duration(stats.get("build_seconds"))))
            if stats.get("instances") is not None:
                column.label(text="{} in memory".format(readable.size(stats.get("memory_bytes"))))
            if stats.get("update"):
                column.label(text="Objects moved: " + stats["update"])
        else:
            layout.label(text="No tree built yet", icon="INFO")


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
        settings = context.scene.kdcast
        column = _settings_column(self.layout)
        costs = column.column(align=True)  # "Node Cost / Triangle / Empty", as "Location X / Y"
        costs.prop(settings, "traversal_cost")
        costs.prop(settings, "intersection_cost", text="Triangle")
        costs.prop(settings, "empty_bonus", text="Empty")
        _mode_and_number(column, settings, "max_depth_mode", "max_depth")
        column.prop(settings, "leaf_size")
        column.prop(settings, "clip")
        column.prop(settings, "instancing")


class KDCAST_PT_preview(_NeedsNative, bpy.types.Panel):
    bl_idname = "KDCAST_PT_preview"
    bl_label = "Ray-cast Preview"
    bl_parent_id = "KDCAST_PT_main"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        state = session.state()
        column = _settings_column(layout)
        column.prop(settings, "view")
        column.prop(settings, "shading")
        column.column(heading="Normals").prop(settings, "smooth_normals", text="Smooth")
        column.prop(settings, "resolution_mode")
        size = column.column(align=True)
        if settings.resolution_mode == CUSTOM_SIZE:
            size.prop(settings, "resolution_x")
            size.prop(settings, "resolution_y")
        else:
            width, height = render_job.output_size(settings, context.scene.render)
            size.label(text="{} × {} px".format(readable.count(width), readable.count(height)))
        column.prop(settings, "resolution_scale")
        column.prop(settings, "region_size")
        column.prop(settings, "tone")
        if state.render_progress is not None:
            if hasattr(layout, "progress"):  # Blender 4.0+
                layout.progress(factor=state.render_progress, text="Rendering… (Esc cancels)")
            else:
                layout.label(text="Rendering {:.0f} %… (Esc cancels)".format(
                    100 * state.render_progress), icon="RENDER_ANIMATION")
        else:
            layout.operator("kdcast.render_preview", icon="RENDER_STILL")
            if state.predicted_seconds is not None:
                _wrapped(layout, context, "Predicted: about {}".format(
                    readable.duration(state.predicted_seconds)), icon="TIME")
        if state.stats.get("instances") is not None:
            why_flat = render_job.needs_flat_scene(settings)
            _wrapped(layout, context, "Instanced scene: traced flattened ({})".format(why_flat)
                     if why_flat else "Instanced scene: traced through the two-level tree"
                     + ("" if settings.intersector == render_job.INSTANCED_INTERSECTOR
                        else " (watertight test)"), icon="INFO")
        if state.pixels:
            column = layout.column(align=True)
            column.active = status.is_current(context)
            column.label(text="{} pixels".format(readable.count(state.pixels)))
            if state.fps_kdtree is not None:
                column.label(text="Kd-tree: {}".format(readable.rate(state.fps_kdtree)))
            if state.fps_brute is not None:
                column.label(text="Every triangle: {}".format(readable.rate(state.fps_brute)))


class KDCAST_PT_preview_tracing(_NeedsNative, bpy.types.Panel):
    bl_label = "Tracing"
    bl_parent_id = "KDCAST_PT_preview"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        settings = context.scene.kdcast
        column = _settings_column(self.layout)
        for name in ("accelerator", "intersector", "shadow_offset", "confirm_seconds"):
            column.prop(settings, name)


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
        col = _settings_column(layout)
        col.prop(settings, "cost_counter")
        _mode_and_number(col, settings, "cost_range_mode", "cost_range_top")
        cost = session.state().cost
        if not cost:
            layout.label(text="Render the preview to see the costs", icon="INFO")
            return
        number = cost_view.number
        low, high = cost["range"]
        box = layout.box()
        box.active = status.is_current(context)  # greyed out, as the preview's numbers, once stale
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
        column = _settings_column(layout)
        depths = column.column(align=True)
        if session.state().stats.get("instances") is not None:
            column.prop(settings, "box_level")
        depths.prop(settings, "box_min_depth")
        depths.prop(settings, "box_max_depth")
        column.prop(settings, "boxes_leaves_only")
        row = layout.row(align=True)
        row.operator("kdcast.show_boxes", icon="MESH_CUBE", text="Show")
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
            _wrapped(layout, context, "{} · polygon {} · {:.4g}".format(
                pick["instancer"] or pick["object"], readable.count(pick["polygon"]),
                pick["distance"]))
        row = layout.row(align=True)
        row.operator("kdcast.detect_collisions", icon="MOD_PHYSICS", text="Detect")
        row.prop(settings, "collision_live", toggle=True, icon="PLAY")
        row.operator("kdcast.clear_collisions", icon="X", text="")
        hit = state.last_collision
        if hit:
            if hit.get("error"):
                _wrapped(layout, context, hit["error"], icon="ERROR")
            else:
                _wrapped(layout, context, collisions.summary(hit))


class KDCAST_PT_report(_NeedsNative, bpy.types.Panel):
    bl_label = "Report"
    bl_parent_id = "KDCAST_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        settings = context.scene.kdcast
        column = _settings_column(layout)
        column.prop(settings, "report_json_path")
        column.prop(settings, "report_markdown_path")
        layout.operator("kdcast.write_report", icon="TEXT")


CLASSES = (KDCAST_PT_main, KDCAST_PT_build_settings, KDCAST_PT_preview, KDCAST_PT_cost_view,
           KDCAST_PT_preview_tracing, KDCAST_PT_boxes, KDCAST_PT_interact, KDCAST_PT_report)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
