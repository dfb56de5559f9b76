"""A stale tree built on a worker thread before an operator that needs it runs (Ray-cast Preview,
Show Bounding Boxes, Write Report).

In the UI such an operator calls ``build_first`` from ``invoke``. When the scene changed since
the last build, the build runs as Build Tree's does (modal_job.py: progress in the panel and the
status bar, Esc cancels, the window keeps answering), and once it is done the operator goes on
from its modal step with ``then(context)``, whose result the modal step returns (and whose
reports show, the operator being the window's modal one). Without this the rebuild would run
inside the operator's first step and hold Blender until it ends.
"""

from .. import scene_tree, session
from .modal_job import ModalJob


def build_first(operator, context, then, smooth_normals=False, nothing="Nothing to trace"):
    """{'RUNNING_MODAL'} after starting the build of a stale tree for ``operator`` (whose
    ``modal`` hands its events to ``operator._job``), or None when the tree is current."""
    build = scene_tree.pending_build(context, smooth_normals=smooth_normals, nothing=nothing)
    if build is None:
        return None
    session.state().changed_while_building = None

    def finish(context, result):
        tree, seconds = result
        scene_tree.adopt(build, tree, seconds, context.view_layer)
        return then(context)
    operator._job = ModalJob(operator, "building the kd-tree", "build_progress", build.run,
                             build.kdcast.Cancelled, finish=finish)
    return operator._job.start(context)
