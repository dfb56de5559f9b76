"""Ray-cast Preview: kdcast.render into the image "kdcast Preview" (preview.py, render_job.py).

Headless (EXEC_DEFAULT, ``blender -b``) it renders synchronously. Invoked from the UI it renders
on a worker thread while a modal handler shows the progress and lets Esc cancel (modal_job.py, as
Build Tree does). A stale tree is first built the same way (build_first.py). Before a render
predicted (RenderJob.predict) to take longer than the Ask Over setting, a dialog says how long and
renders only on OK.
"""

import bpy
from bpy.props import BoolProperty, StringProperty

from .. import build_params, preview, readable, session
from .build_first import build_first
from .common import redraw_areas, reported
from .modal_job import ModalJob


class KDCAST_OT_render_preview(bpy.types.Operator):
    """Ray-cast the scene into the image "kdcast Preview" and time it"""
    bl_idname = "kdcast.render_preview"
    bl_label = "Ray-cast Preview"
    bl_options = {"REGISTER"}

    # Set by invoke when it asked first: the dialog's OK runs execute, which then starts the
    # render as invoke would have.
    confirmed: BoolProperty(options={"HIDDEN", "SKIP_SAVE"})
    question: StringProperty(options={"HIDDEN", "SKIP_SAVE"})  # the dialog's lines
    after_build: BoolProperty(options={"HIDDEN", "SKIP_SAVE"})  # invoked again by build_first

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
        return reported(self, self._build_ask_or_start, context)

    def _build_ask_or_start(self, context):
        started = build_first(self, context, smooth_normals=context.scene.kdcast.smooth_normals)
        return started if started is not None else self._ask_or_start(context)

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

    # -- modal (UI): worker thread + progress + Esc (modal_job.py) -------------------------
    def _start(self, context):
        job = preview.prepare_job(context, allow_viewport=True)
        session.state().predicted_seconds = None
        self._job = ModalJob(self, "rendering the preview", "render_progress", job.render,
                             job.kdcast.Cancelled,
                             finish=lambda context, result: self._finish(context, job, result))
        return self._job.start(context)

    def modal(self, context, event):
        return self._job.modal(context, event)

    def _finish(self, context, job, result):
        image, seconds = result
        self.report({"INFO"}, preview.finish(context, job, image, seconds))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_render_preview,)
