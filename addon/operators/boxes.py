"""Show / clear the kd-tree's node boxes as wireframes in the "kdcast Boxes" collection.

One mesh object per tree depth (so the Outliner can hide levels), built with foreach_set and
drawn in its depth colour by box_drawing.
"""

import colorsys

import bpy
import numpy as np

from .. import box_drawing, owned
from ..box_drawing import BOXES_COLLECTION
from ..tree_boxes import select_boxes, shrunk_wire_boxes
from .common import OperatorError, redraw_areas, reported, scene_state, settings_of

# Beyond this many boxes the viewport crawls; ask for a narrower depth range instead.
MAX_BOXES = 2_000_000


def depth_color(depth, max_depth):
    """Root red through the spectrum to the deepest level blue."""
    hue = 0.66 * depth / max(max_depth, 1)
    return (*colorsys.hsv_to_rgb(hue, 0.9, 1.0), 1.0)


def boxes_object_name(depth):
    return "{} d{:02d}".format(BOXES_COLLECTION, depth)


class KDCAST_OT_show_boxes(bpy.types.Operator):
    """Draw the kd-tree's node boxes, each shrunk to 0.99^depth of its size"""
    bl_idname = "kdcast.show_boxes"
    bl_label = "Show Bounding Boxes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        return reported(self, self._show, context)

    def _show(self, context):
        settings = settings_of(context)
        if settings.box_min_depth > settings.box_max_depth:
            raise OperatorError("Min Depth ({}) is larger than Max Depth ({})".format(
                settings.box_min_depth, settings.box_max_depth))
        state = scene_state(context, smooth_normals=settings.smooth_normals)
        lower, upper, depth = state.tree.boxes()
        depth = np.asarray(depth)
        chosen = select_boxes(depth, settings.box_min_depth, settings.box_max_depth,
                              settings.boxes_leaves_only, state.tree.leaf_mask())
        if len(chosen) > MAX_BOXES:
            raise OperatorError("{} boxes are too many to draw (limit {}): narrow the depth range "
                                "or draw leaves only".format(len(chosen), MAX_BOXES))
        owned.remove_collection(BOXES_COLLECTION)
        if len(chosen) == 0:
            self.report({"WARNING"}, "No tree nodes in depths {}-{}".format(
                settings.box_min_depth, settings.box_max_depth))
            return {"FINISHED"}
        coll = owned.collection(context.scene, BOXES_COLLECTION)
        deepest = int(depth.max())
        for level in np.unique(depth[chosen]):
            nodes = chosen[depth[chosen] == level]
            vertices, edges = shrunk_wire_boxes(lower[nodes], upper[nodes], depth[nodes])
            obj = owned.mesh_object(coll, boxes_object_name(int(level)), vertices, edges=edges,
                                    color=depth_color(int(level), deepest))
            box_drawing.mark_loose_edges(obj.data)
            obj.hide_select = True  # clicks go to the scene, not the wireframes
            obj["kdcast_depth"] = int(level)
        redraw_areas(context, "VIEW_3D")
        self.report({"INFO"}, "kdcast: {} boxes drawn in '{}'".format(len(chosen), BOXES_COLLECTION))
        return {"FINISHED"}


class KDCAST_OT_clear_boxes(bpy.types.Operator):
    """Remove the kd-tree boxes (the "kdcast Boxes" collection and its meshes)"""
    bl_idname = "kdcast.clear_boxes"
    bl_label = "Clear Boxes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        removed = owned.remove_collection(BOXES_COLLECTION)
        redraw_areas(context, "VIEW_3D")
        self.report({"INFO"}, "kdcast: removed {} box object(s)".format(removed))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_show_boxes, KDCAST_OT_clear_boxes)


def register():
    box_drawing.register()


def unregister():
    box_drawing.unregister()
