"""Ray-cast Preview: kdcast.render into the image "kdcast Preview" (preview.py, render_job.py).

Headless (EXEC_DEFAULT, ``blender -b``) it renders synchronously. Invoked from the UI it renders
on a worker thread (background.BackgroundJob; kdcast releases the GIL) while a modal handler shows
the progress and lets Esc cancel.
"""

import bpy

from .. import preview, session
from ..background import BackgroundJob
from .common import redraw_areas, reported


class KDCAST_OT_render_preview(bpy.types.Operator):
    """Ray-cast the scene through the kd-tree (or the linear list) into "kdcast Preview\""""
    bl_idname = "kdcast.render_preview"
    bl_label = "Ray-cast Preview"
    bl_options = {"REGISTER"}

    def execute(self, context):
        return reported(self, self._render_now, context)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        if session.state().render_progress is not None:
            self.report({"WARNING"}, "A kdcast preview is already rendering (Esc cancels it)")
            return {"CANCELLED"}
        return reported(self, self._start, context)

    # -- synchronous (scripts, blender -b) --------------------------------------------------
    def _render_now(self, context):
        job = preview.prepare_job(context, allow_viewport=not bpy.app.background)
        image, seconds = job.render()
        self.report({"INFO"}, preview.finish(context, job, image, seconds))
        return {"FINISHED"}

    # -- modal (UI): worker thread + progress + Esc ----------------------------------------
    def _start(self, context):
        job = preview.prepare_job(context, allow_viewport=True)
        self._job = job
        self._render = BackgroundJob(job.render, cancelled_type=job.kdcast.Cancelled,
                                     name="kdcast preview")
        window_manager = context.window_manager
        self._timer = window_manager.event_timer_add(0.1, window=context.window)
        window_manager.modal_handler_add(self)
        window_manager.progress_begin(0, 100)
        context.workspace.status_text_set("kdcast preview: rendering, Esc to cancel")
        session.state().render_progress = 0.0
        self._render.start()
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        render = self._render
        if event.type == "ESC" and event.value == "PRESS":
            render.cancel()
            self._stop(context)
            self.report({"WARNING"}, "kdcast preview cancelled")
            return {"CANCELLED"}
        if event.type == "TIMER":
            if render.running:
                session.state().render_progress = render.fraction
                context.window_manager.progress_update(int(100 * render.fraction))
                redraw_areas(context, "VIEW_3D")
                return {"RUNNING_MODAL"}
            self._stop(context)
            return reported(self, self._collect, context)
        return {"PASS_THROUGH"}

    def _collect(self, context):
        render = self._render
        if render.was_cancelled():
            self.report({"WARNING"}, "kdcast preview cancelled")
            return {"CANCELLED"}
        if render.error is not None:
            raise render.error
        image, seconds = render.result
        self.report({"INFO"}, preview.finish(context, self._job, image, seconds))
        return {"FINISHED"}

    def _stop(self, context):
        window_manager = context.window_manager
        window_manager.event_timer_remove(self._timer)
        window_manager.progress_end()
        context.workspace.status_text_set(None)
        session.state().render_progress = None
        redraw_areas(context, "VIEW_3D")


CLASSES = (KDCAST_OT_render_preview,)
