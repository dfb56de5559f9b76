"""Ray-cast Preview: kdcast.render into the image "kdcast Preview" (preview.py, render_job.py).

Headless (EXEC_DEFAULT, ``blender -b``) it renders synchronously. Invoked from the UI it renders
on a worker thread (background.BackgroundJob; kdcast releases the GIL) while a modal handler shows
the progress and lets Esc cancel. Before a render predicted (RenderJob.predict) to take longer
than the Ask Over setting, a dialog says how long and renders only on OK.
"""

import bpy
from bpy.props import BoolProperty, StringProperty

from .. import build_params, preview, readable, session
from ..background import BackgroundJob
from .common import redraw_areas, reported


class KDCAST_OT_render_preview(bpy.types.Operator):
    """Ray-cast the scene into the image "kdcast Preview" and time it"""
    bl_idname = "kdcast.render_preview"
    bl_label = "Ray-cast Preview"
    bl_options = {"REGISTER"}

    # Set by invoke when it asked first: the dialog's OK runs execute, which then starts the
    # render as invoke would have.
    confirmed: BoolProperty(options={"HIDDEN", "SKIP_SAVE"})
    question: StringProperty(options={"HIDDEN", "SKIP_SAVE"})  # the dialog's lines

    def execute(self, context):
        if self.confirmed and not bpy.app.background and context.window is not None:
            return reported(self, self._start, context)
        return reported(self, self._render_now, context)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        if session.state().render_progress is not None:
            self.report({"WARNING"}, "A kdcast preview is already rendering (Esc cancels it)")
            return {"CANCELLED"}
        return reported(self, self._ask_or_start, context)

    # -- the prediction, and the dialog before a slow render ---------------------------------
    def _ask_or_start(self, context):
        limit = context.scene.kdcast.confirm_seconds
        if limit > 0:
            job = preview.prepare_job(context, allow_viewport=True)
            threads = build_params.thread_total(job.kdcast, job.threads)
            prediction = job.predict(threads, limit=limit)
            if prediction is not None and prediction.seconds > limit:
                session.state().predicted_seconds = prediction.seconds
                redraw_areas(context, "VIEW_3D")
                self.question = "\n".join((
                    "This preview should take about {}.".format(
                        readable.duration(prediction.seconds)),
                    "({} pixels of its centre took {}; Esc cancels a render".format(
                        readable.count(prediction.probe_pixels),
                        readable.duration(prediction.probe_seconds)),
                    "at any time. Ask Over under Tracing sets when to ask.)"))
                self.confirmed = True
                self.report({"INFO"}, "kdcast preview: about {} predicted".format(
                    readable.duration(prediction.seconds)))
                return context.window_manager.invoke_props_dialog(self, width=360)
        return self._start(context)

    def draw(self, context):
        layout = self.layout
        for i, line in enumerate(self.question.splitlines()):
            layout.label(text=line, icon="TIME" if i == 0 else "BLANK1")
        layout.label(text="Render it?", icon="BLANK1")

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
        session.state().predicted_seconds = None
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
