"""Build Tree: export the scene and build the SAH kd-tree over it (scene_tree.py, tree_build.py)."""

import bpy

from .. import native, scene_tree
from ..errors import UserError
from ..tree_build import stats_summary
from .common import reported


class KDCAST_OT_build_tree(bpy.types.Operator):
    """Export the visible scene and build the kd-tree over its triangles"""
    bl_idname = "kdcast.build_tree"
    bl_label = "Build Tree"
    bl_options = {"REGISTER"}

    def execute(self, context):
        return reported(self, self._build, context)

    def _build(self, context):
        native.require("tree")  # before the export: a missing module is the first thing to say
        arrays = scene_tree.export(context, smooth_normals=context.scene.kdcast.smooth_normals)
        if arrays.triangle_count == 0:
            raise UserError("Nothing to build: " + scene_tree.NO_TRIANGLES)
        state = scene_tree.rebuild(context, arrays)
        self.report({"INFO"}, "kdcast: " + stats_summary(state.stats))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_build_tree,)
