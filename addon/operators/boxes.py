"""Show / Clear Bounding Boxes: the kd-tree's node boxes as wireframes (boxes.py)."""

import bpy
import numpy as np

from .. import boxes, readable, scene_tree
from ..errors import UserError
from ..instanced_arrays import InstancedArrays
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
        trees = [(state.tree, None)]
        if settings.box_level == "OBJECT" and isinstance(state.arrays, InstancedArrays):
            trees = self._object_trees(context, state)
        drawn = boxes.show(context.scene, trees, settings.box_min_depth,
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

    @staticmethod
    def _object_trees(context, state):
        """(mesh tree, its world matrix) of every part of the active object's mesh: the object
        itself, else the first instance it makes (a collection empty, a scatter). A mesh of
        several material slots is one native mesh tree per slot, standing in the same place."""
        active = context.view_layer.objects.active
        if active is None:
            raise UserError("Level Active Object draws the active object's mesh tree: make an "
                            "object active")
        arrays = state.arrays
        sources = [i for i, o in enumerate(arrays.objects)
                   if (o.name == active.name and not o.is_instance) or o.instancer == active.name]
        if not sources:
            raise UserError("The active object '{}' shows no triangles of its own and makes no "
                            "instances: choose another, or Level Instances".format(active.name))
        native = arrays.native
        parts = np.flatnonzero(native.instance_source == sources[0])
        matrices = arrays.native_matrices()
        return [(state.tree.meshes[int(native.instance_part[p])], matrices[p]) for p in parts]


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
