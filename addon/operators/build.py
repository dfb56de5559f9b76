"""Build Tree: export the scene and build the SAH kd-tree over it (scene_tree.py, tree_build.py).

Headless (EXEC_DEFAULT, ``blender -b``) it builds synchronously. Pressed in the UI it builds on a
worker thread with progress in the panel and the status bar, and Esc cancels (modal_job.py), the
way Ray-cast Preview renders.
"""

import bpy

from .. import scene_tree, session
from ..tree_build import stats_summary
from .common import reported
from .modal_job import ModalJob


class KDCAST_OT_build_tree(bpy.types.Operator):
    """Export the visible scene and build the kd-tree over its triangles"""
    bl_idname = "kdcast.build_tree"
    bl_label = "Build Tree"
    bl_options = {"REGISTER"}

    def execute(self, context):
        return reported(self, self._build_now, context)

    def _build_now(self, context):
        state = scene_tree.rebuild(context, scene_tree.export_to_build(context))
        self.report({"INFO"}, "kdcast: " + stats_summary(state.stats))
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        busy = session.state().busy()
        if busy:
            self.report({"WARNING"}, "kdcast is busy with a {} (Esc cancels it)".format(busy))
            return {"CANCELLED"}
        return reported(self, self._start, context)

    def _start(self, context):
        build = scene_tree.prepare_build(context, scene_tree.export_to_build(context))
        session.state().changed_while_building = None
        self._job = ModalJob(self, "building the kd-tree", "build_progress", build.run,
                             build.kdcast.Cancelled,
                             finish=lambda context, result: self._finish(context, build, result))
        return self._job.start(context)

    def modal(self, context, event):
        return self._job.modal(context, event)

    def _finish(self, context, build, result):
        tree, seconds = result
        state = scene_tree.adopt(build, tree, seconds, context.view_layer)
        self.report({"INFO"}, "kdcast: " + stats_summary(state.stats))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_build_tree,)
