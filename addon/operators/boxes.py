"""Show / Clear Bounding Boxes: the kd-tree's node boxes as wireframes (boxes.py)."""

import bpy

from .. import boxes, readable, scene_tree
from .common import redraw_areas, reported


class KDCAST_OT_show_boxes(bpy.types.Operator):
    """Draw the kd-tree's node boxes in the viewport, one colour per tree level"""
    bl_idname = "kdcast.show_boxes"
    bl_label = "Show Bounding Boxes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        return reported(self, self._show, context)

    def _show(self, context):
        settings = context.scene.kdcast
        boxes.check_depths(settings.box_min_depth, settings.box_max_depth)
        state = scene_tree.current(context, smooth_normals=settings.smooth_normals,
                                   nothing="No boxes to show")
        drawn = boxes.show(context.scene, state.tree, settings.box_min_depth,
                           settings.box_max_depth, settings.boxes_leaves_only)
        if drawn == 0:
            self.report({"WARNING"}, "The tree has no nodes at depths {}-{}: lower Depth From "
                                     "(its deepest level is {})".format(
                                         settings.box_min_depth, settings.box_max_depth,
                                         state.stats.get("max_depth")))
            return {"FINISHED"}
        redraw_areas(context, "VIEW_3D")
        self.report({"INFO"}, "kdcast: {} boxes drawn in '{}'".format(readable.count(drawn),
                                                                      boxes.BOXES_COLLECTION))
        return {"FINISHED"}


class KDCAST_OT_clear_boxes(bpy.types.Operator):
    """Remove the kd-tree's boxes from the scene"""
    bl_idname = "kdcast.clear_boxes"
    bl_label = "Clear Boxes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        removed = boxes.clear()
        redraw_areas(context, "VIEW_3D")
        self.report({"INFO"}, "kdcast: removed {} box object(s)".format(removed))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_show_boxes, KDCAST_OT_clear_boxes)
