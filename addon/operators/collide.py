"""Detect Collisions / Clear Highlight: the triangles touching the active object (collisions.py)."""

import bpy

from .. import collisions
from .common import redraw_areas, reported


class KDCAST_OT_detect_collisions(bpy.types.Operator):
    """Find every scene triangle that intersects or touches the active object"""
    bl_idname = "kdcast.detect_collisions"
    bl_label = "Detect Collisions"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        return reported(self, self._detect, context)

    def _detect(self, context):
        result = collisions.detect(context, context.view_layer.objects.active)
        redraw_areas(context, "VIEW_3D")
        self.report({"INFO"}, "kdcast: " + collisions.summary(result))
        return {"FINISHED"}


class KDCAST_OT_clear_collisions(bpy.types.Operator):
    """Remove the collision highlight and its result"""
    bl_idname = "kdcast.clear_collisions"
    bl_label = "Clear Highlight"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        collisions.clear()
        redraw_areas(context, "VIEW_3D")
        return {"FINISHED"}


CLASSES = (KDCAST_OT_detect_collisions, KDCAST_OT_clear_collisions)
