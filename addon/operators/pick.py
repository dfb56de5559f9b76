"""Select Triangle: click a triangle in a 3D Viewport (the button waits for that click, as an
eyedropper does), or pass ``origin`` and ``direction`` from a script; Clear Pick removes the
pick's highlight. The logic is in pick.py."""

import bpy
from bpy.props import FloatVectorProperty

from .. import pick
from .common import redraw_areas, reported

WAITING = "kdcast Select Triangle: click a triangle in the 3D Viewport (Esc / right-click cancels)"
# Events that keep navigating the view while the operator waits for the click.
NAVIGATION = {"MIDDLEMOUSE", "WHEELUPMOUSE", "WHEELDOWNMOUSE", "WHEELINMOUSE", "WHEELOUTMOUSE",
              "TRACKPADPAN", "TRACKPADZOOM", "MOUSEROTATE", "MOUSESMARTZOOM", "MOUSEMOVE",
              "INBETWEEN_MOUSEMOVE", "NDOF_MOTION", "TIMER", "TIMER_REPORT", "TIMERREGION"}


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
        given = self.properties.is_property_set("direction")
        if given or bpy.app.background or context.window is None:
            return self.execute(context)
        # Wait for a click in a viewport. The click that pressed the button (or chose the menu
        # entry) is over the sidebar or a menu, never over the scene: it is not the pick.
        context.window.cursor_modal_set("EYEDROPPER")
        context.workspace.status_text_set(WAITING)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            self._end(context)
            return {"CANCELLED"}
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            region, region_3d = pick.viewport_under(context.window.screen, event.mouse_x,
                                                    event.mouse_y)
            if region is None:  # on the sidebar, a header, another editor: keep waiting
                return {"RUNNING_MODAL"}
            self._end(context)
            self.origin, self.direction = pick.ray_under_mouse(
                region, region_3d, event.mouse_x - region.x, event.mouse_y - region.y)
            return self.execute(context)
        if event.type in NAVIGATION:
            return {"PASS_THROUGH"}  # keep navigating (and drawing) while choosing
        return {"RUNNING_MODAL"}

    def _end(self, context):
        context.window.cursor_modal_restore()
        context.workspace.status_text_set(None)


class KDCAST_OT_clear_pick(bpy.types.Operator):
    """Remove the picked triangle's highlight (the face stays selected in its mesh)"""
    bl_idname = "kdcast.clear_pick"
    bl_label = "Clear Pick"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        pick.clear()
        redraw_areas(context, "VIEW_3D")
        return {"FINISHED"}


CLASSES = (KDCAST_OT_select_triangle, KDCAST_OT_clear_pick)
