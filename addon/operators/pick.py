"""Select Triangle: click a triangle in a 3D Viewport (the button starts an eyedropper), or pass
``origin`` and ``direction`` from a script. The logic is in pick.py."""

import bpy
from bpy.props import FloatVectorProperty

from .. import pick
from .common import redraw_areas, reported


class KDCAST_OT_select_triangle(bpy.types.Operator):
    """Click a triangle: the ray under the mouse through the kd-tree selects the front-most face"""
    bl_idname = "kdcast.select_triangle"
    bl_label = "Select Triangle"
    bl_options = {"REGISTER", "UNDO"}

    origin: FloatVectorProperty(name="Origin", size=3, subtype="XYZ",
                                description="Ray origin in world space (scripts)",
                                options={"SKIP_SAVE"})
    direction: FloatVectorProperty(name="Direction", size=3, subtype="XYZ",
                                   description="Ray direction in world space (scripts)",
                                   options={"SKIP_SAVE"})

    def execute(self, context):
        return reported(self, self._pick, context)

    def _pick(self, context):
        result = pick.pick(context, self.origin, self.direction)
        redraw_areas(context, "VIEW_3D")
        if result is None:
            self.report({"WARNING"}, "kdcast: the ray hits nothing")
            return {"CANCELLED"}
        self.report({"INFO"}, "kdcast: '{}' polygon {} at distance {:.4g}{}".format(
            result["instancer"] or result["object"], result["polygon"], result["distance"],
            "" if result["face_selected"] else " (face not selectable: instance or modifiers)"))
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        if context.area is not None and context.area.type == "VIEW_3D" and \
                context.region is not None and context.region.type == "WINDOW":
            return self._pick_at(context, context.region, context.region_data,
                                 event.mouse_region_x, event.mouse_region_y)
        # Started from the sidebar button: wait for a click in a viewport.
        context.window.cursor_modal_set("EYEDROPPER")
        context.workspace.status_text_set("kdcast: click a triangle in a 3D Viewport "
                                          "(Esc / right-click cancels)")
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _pick_at(self, context, region, region_3d, x, y):
        self.origin, self.direction = pick.ray_under_mouse(region, region_3d, x, y)
        return self.execute(context)

    def modal(self, context, event):
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            self._end(context)
            return {"CANCELLED"}
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            region, region_3d = pick.viewport_under(context.window.screen, event.mouse_x,
                                                    event.mouse_y)
            if region is None:
                return {"RUNNING_MODAL"}
            self._end(context)
            return self._pick_at(context, region, region_3d, event.mouse_x - region.x,
                                 event.mouse_y - region.y)
        if event.type in {"MIDDLEMOUSE", "WHEELUPMOUSE", "WHEELDOWNMOUSE", "MOUSEMOVE"}:
            return {"PASS_THROUGH"}  # keep navigating while choosing
        return {"RUNNING_MODAL"}

    def _end(self, context):
        context.window.cursor_modal_restore()
        context.workspace.status_text_set(None)


CLASSES = (KDCAST_OT_select_triangle,)

