"""Write Report: the "kdcast Report" Text datablock, plus optional JSON and Markdown files
(report.py)."""

import json

import bpy
from bpy.props import StringProperty

from .. import native, report, scene_tree, session
from ..errors import UserError
from .build_first import build_first
from .common import reported


class KDCAST_OT_write_report(bpy.types.Operator):
    """Write the tree's statistics and the preview's speed to the "kdcast Report" text and files"""
    bl_idname = "kdcast.write_report"
    bl_label = "Write Report"
    bl_options = {"REGISTER"}

    json_path: StringProperty(name="JSON Path", subtype="FILE_PATH", options={"SKIP_SAVE"},
                              description="Write the report here as JSON (optional)")
    markdown_path: StringProperty(name="Markdown Path", subtype="FILE_PATH",
                                  options={"SKIP_SAVE"},
                                  description="Write the report here as Markdown (optional)")

    def execute(self, context):
        return reported(self, self._write, context)

    def invoke(self, context, event):
        # In the UI a stale tree is rebuilt in the background first (build_first.py); a scene
        # without a tree to build is written as it is, by execute, which says why.
        if bpy.app.background or context.window is None or session.state().busy():
            return self.execute(context)
        try:
            started = build_first(self, context, self._write,
                                  smooth_normals=context.scene.kdcast.smooth_normals)
        except (UserError, native.NativeUnavailable):
            started = None
        return started if started is not None else self.execute(context)

    def modal(self, context, event):
        return self._job.modal(context, event)

    def _write(self, context):
        settings = context.scene.kdcast
        if session.state().busy():
            raise UserError("kdcast is busy with a {}: wait for it, or press Esc to cancel it, "
                            "then write the report".format(session.state().busy()))
        json_path = self.json_path or settings.report_json_path
        markdown_path = self.markdown_path or settings.report_markdown_path
        for path in (json_path, markdown_path):  # refuse a bad path before writing anything
            if path:
                report.checked_path(path)
        warning = None
        try:
            # Never the statistics of a scene that changed: a stale tree is rebuilt first.
            scene_tree.current(context, smooth_normals=settings.smooth_normals)
        except (UserError, native.NativeUnavailable) as exc:  # write what there is
            warning = str(exc)
            if isinstance(exc, UserError) and session.state().tree is not None:
                session.reset()  # the tree was of objects that are gone: report none
        content = report.build_report(context)
        markdown = report.to_markdown(content)
        report.write_text(markdown)
        written = [report.REPORT_TEXT_NAME]
        if json_path:
            written.append(report.write_file(json_path, json.dumps(content, indent=2) + "\n"))
        if markdown_path:
            written.append(report.write_file(markdown_path, markdown))
        if warning:
            self.report({"WARNING"}, "kdcast report without a tree: " + warning)
        else:
            self.report({"INFO"}, "kdcast report written: " + ", ".join(written))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_write_report,)
