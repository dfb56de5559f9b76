"""Show / Clear Bounding Boxes: the kd-tree's node boxes as wireframes (boxes.py)."""

import bpy

from .. import boxes, scene_tree
from .common import redraw_areas, reported


class KDCAST_OT_show_boxes(bpy.types.Operator):
    """Draw the kd-tree's node boxes, each shrunk to 0.99^depth of its size"""
    bl_idname = "kdcast.show_boxes"
    bl_label = "Show Bounding Boxes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        return reported(self, self._show, context)

    def _show(self, context):
        settings = context.scene.kdcast
        boxes.check_depths(settings.box_min_depth, settings.box_max_depth)
        state = scene_tree.current(context, smooth_normals=settings.smooth_normals)
        drawn = boxes.show(context.scene, state.tree, settings.box_min_depth,
                           settings.box_max_depth, settings.boxes_leaves_only)
        if drawn == 0:
            self.report({"WARNING"}, "No tree nodes in depths {}-{}".format(
                settings.box_min_depth, settings.box_max_depth))
            return {"FINISHED"}
        redraw_areas(context, "VIEW_3D")
        self.report({"INFO"}, "kdcast: {} boxes drawn in '{}'".format(drawn, boxes.BOXES_COLLECTION))
        return {"FINISHED"}


class KDCAST_OT_clear_boxes(bpy.types.Operator):
    """Remove the kd-tree boxes (the "kdcast Boxes" collection and its meshes)"""
    bl_idname = "kdcast.clear_boxes"
    bl_label = "Clear Boxes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        removed = boxes.clear()
        redraw_areas(context, "VIEW_3D")
        self.report({"INFO"}, "kdcast: removed {} box object(s)".format(removed))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_show_boxes, KDCAST_OT_clear_boxes)
