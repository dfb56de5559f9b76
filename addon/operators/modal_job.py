"""One long kdcast call on a worker thread while Blender stays responsive, for an operator's
modal mode (Build Tree and Ray-cast Preview use it).

The operator starts a ModalJob from ``invoke`` and hands it every event from ``modal``. The job
runs in a background.BackgroundJob (kdcast releases the GIL) and is polled on a timer: the
fraction done goes to the status bar, the cursor's progress indicator and the session (the panel
draws it); Esc cancels within kdcast's next progress call (about 40 ms); every other event passes
through, so the viewport keeps redrawing and answering. ``finish(context, result)`` runs on the
main thread once the work is done.
"""

from .. import session
from ..background import BackgroundJob
from .common import redraw_areas, reported

POLL_SECONDS = 0.1


class ModalJob:
    def __init__(self, operator, activity, progress_field, work, cancelled_type, finish):
        self.operator = operator
        self.activity = activity              # "building the kd-tree": the status bar says it
        self.progress_field = progress_field  # the session's attribute: 0..1 while running
        self.finish = finish
        self.job = BackgroundJob(work, cancelled_type=cancelled_type, name="kdcast " + activity)
        self._timer = None

    def start(self, context, *, operator_is_modal=False):
        """Start the work; {'RUNNING_MODAL'}. ``operator_is_modal``: the operator runs modal
        already (this job follows another from its ``finish``), so it is not added again."""
        window_manager = context.window_manager
        self._timer = window_manager.event_timer_add(POLL_SECONDS, window=context.window)
        if not operator_is_modal:
            window_manager.modal_handler_add(self.operator)
        window_manager.progress_begin(0, 100)
        self._show(context, 0.0)
        self.job.start()
        return {"RUNNING_MODAL"}

    def _show(self, context, fraction):
        setattr(session.state(), self.progress_field, fraction)
        context.workspace.status_text_set("kdcast: {} {:.0f} % (Esc cancels)".format(
            self.activity, 100 * fraction))
        context.window_manager.progress_update(int(100 * fraction))
        redraw_areas(context, "VIEW_3D")

    def modal(self, context, event):
        job = self.job
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel()
            self._stop(context)
            self.operator.report({"WARNING"}, "kdcast: {} cancelled".format(self.activity))
            return {"CANCELLED"}
        if event.type == "TIMER":
            if job.running:
                self._show(context, job.fraction)
                return {"RUNNING_MODAL"}
            self._stop(context)
            return reported(self.operator, self._collect, context)
        return {"PASS_THROUGH"}

    def _collect(self, context):
        job = self.job
        if job.was_cancelled():
            self.operator.report({"WARNING"}, "kdcast: {} cancelled".format(self.activity))
            return {"CANCELLED"}
        if job.error is not None:
            raise job.error
        return self.finish(context, job.result)

    def _stop(self, context):
        window_manager = context.window_manager
        window_manager.event_timer_remove(self._timer)
        window_manager.progress_end()
        context.workspace.status_text_set(None)
        setattr(session.state(), self.progress_field, None)
        redraw_areas(context, "VIEW_3D")
