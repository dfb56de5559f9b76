"""Build tree: export the scene and build the SAH kd-tree over it."""

import bpy

from .. import native
from .common import build_tree, export, reported, settings_of, OperatorError


def stats_summary(stats):
    return ("{triangles} triangles, {nodes} nodes, {leaves} leaves, depth {min_depth}-{max_depth}, "
            "built in {build_seconds:.3f} s".format(**stats))


class KDCAST_OT_build_tree(bpy.types.Operator):
    """Export the visible scene and build the kd-tree over its triangles"""
    bl_idname = "kdcast.build_tree"
    bl_label = "Build Tree"
    bl_options = {"REGISTER"}

    def execute(self, context):
        return reported(self, self._build, context)

    def _build(self, context):
        kdcast = native.require("tree")
        arrays = export(context, smooth_normals=settings_of(context).smooth_normals)
        if arrays.triangle_count == 0:
            raise OperatorError("Nothing to build: the scene has no visible mesh triangles "
                                "(hidden, non-render and kdcast's own objects are left out)")
        state = build_tree(kdcast, context, arrays)
        state.export_seconds = arrays.seconds
        self.report({"INFO"}, "kdcast: " + stats_summary(state.stats))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_build_tree,)
