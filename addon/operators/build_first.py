"""A stale tree built on a worker thread before an operator that traces runs (Ray-cast Preview).

In the UI an operator that needs the tree calls ``build_first`` from ``invoke``. When the scene
changed since the last build, the build runs as Build Tree's does (modal_job.py: progress in the
panel and the status bar, Esc cancels, the window keeps answering), and when it is done the
operator is invoked again with ``after_build`` set: it then finds its tree current and goes on
(asking first, tracing). Without this the rebuild would run inside the operator's first step and
hold Blender until it ends.
"""

import bpy

from .. import scene_tree, session
from .modal_job import ModalJob


def build_first(operator, context, smooth_normals=False, nothing="Nothing to trace"):
    """{'RUNNING_MODAL'} after starting the build of a stale tree for ``operator`` (which must
    have an ``after_build`` property and hand its modal events to ``operator._job``), or None
    when the tree is current or the operator already waited for one build."""
    if operator.after_build:
        return None  # the scene changed again during that build: rebuild here, do not loop
    build = scene_tree.pending_build(context, smooth_normals=smooth_normals, nothing=nothing)
    if build is None:
        return None
    session.state().changed_while_building = None
    operator._job = ModalJob(operator, "building the kd-tree", "build_progress", build.run,
                             build.kdcast.Cancelled,
                             finish=lambda context, result: _then(context, operator, build, result))
    return operator._job.start(context)


def _then(context, operator, build, result):
    tree, seconds = result
    scene_tree.adopt(build, tree, seconds, context.view_layer)
    # A running operator names itself "KDCAST_OT_render_preview", bpy.ops "kdcast.render_preview".
    module, _, name = operator.bl_idname.partition("_OT_")
    getattr(getattr(bpy.ops, module.lower()), name)("INVOKE_DEFAULT", after_build=True)
    return {"FINISHED"}
