"""Write report: the "kdcast Report" Text datablock, plus optional JSON and Markdown files."""

import json
import os

import bpy
from bpy.props import StringProperty

from .. import native, session
from ..report import build_report, to_markdown
from .common import OperatorError, reported, scene_state, settings_of

REPORT_TEXT_NAME = "kdcast Report"


def write_text(markdown):
    text = bpy.data.texts.get(REPORT_TEXT_NAME) or bpy.data.texts.new(REPORT_TEXT_NAME)
    text.clear()
    text.write(markdown)
    return text


def _write_file(path, content):
    path = bpy.path.abspath(path)
    folder = os.path.dirname(path)
    try:
        if folder:
            os.makedirs(folder, exist_ok=True)
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(content)
    except OSError as exc:
        raise OperatorError("Cannot write the report to '{}': {}".format(path, exc)) from exc
    return path


class KDCAST_OT_write_report(bpy.types.Operator):
    """Write the tree statistics, preview FPS and sweep-step code locations as a report"""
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

    def _write(self, context):
        settings = settings_of(context)
        warning = None
        if session.state().tree is None:
            try:
                scene_state(context, smooth_normals=settings.smooth_normals)
            except (OperatorError, native.NativeUnavailable) as exc:  # write what there is
                warning = str(exc)
        report = build_report(context)
        markdown = to_markdown(report)
        write_text(markdown)
        written = [REPORT_TEXT_NAME]
        json_path = self.json_path or settings.report_json_path
        markdown_path = self.markdown_path or settings.report_markdown_path
        if json_path:
            written.append(_write_file(json_path, json.dumps(report, indent=2) + "\n"))
        if markdown_path:
            written.append(_write_file(markdown_path, markdown))
        if warning:
            self.report({"WARNING"}, "kdcast report without a tree: " + warning)
        else:
            self.report({"INFO"}, "kdcast report written: " + ", ".join(written))
        return {"FINISHED"}


CLASSES = (KDCAST_OT_write_report,)
