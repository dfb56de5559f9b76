"""The kdcast report: tree statistics, preview timings and the sweep steps' code locations.

``build_report(context)`` gathers the session's last results into a JSON-ready dict;
``to_markdown(report)`` formats it for people; ``write_text`` and ``write_file`` put it in the
"kdcast Report" Text datablock and in files. Used by operators/report.py and headless scripts.
"""

import datetime
import math
import os
import platform

import bpy

from . import build_params, cost_view, native, session
from .errors import UserError
from .render_job import shading_name

STAT_KEYS = ("triangles", "nodes", "leaves", "empty_leaves", "references", "min_depth",
             "max_depth", "sah_cost", "expected_nodes", "expected_tests", "memory_bytes", "build_seconds")
# An instanced scene's numbers (tree_build.TreeBuild.store adds them; None for a flattened tree).
INSTANCE_KEYS = ("instances", "meshes", "unique_triangles", "shown_triangles", "tree_instances",
                 "top_level_seconds", "update")
REPORT_TEXT_NAME = "kdcast Report"


def _finite(value):
    """JSON has no inf/NaN: report them as None (not measured / not meaningful)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _sweep_steps():
    module = native.load()
    if module is None or not hasattr(module, "sweep_steps"):
        return None, native.error() or "this kdcast build has no sweep_steps()"
    steps = {}
    for name, (path, first, last) in module.sweep_steps().items():
        steps[name] = {"file": str(path), "first_line": int(first), "last_line": int(last)}
    return steps, None


def _threads_run(module, threads):
    """The thread count the last build or render ran on (threads None: all cores)."""
    if module is not None and hasattr(module, "hardware_threads"):
        return int(build_params.thread_total(module, threads))
    return threads or os.cpu_count()


def build_report(context):
    """The report of the session's tree and last preview renders, as a JSON-ready dict."""
    state = session.state()
    settings = context.scene.kdcast
    stats = state.stats or {}
    steps, steps_error = _sweep_steps()
    module = native.load()
    threads = state.threads if state.threads is not None else build_params.threads(settings)
    report = {
        "blender_version": bpy.app.version_string,
        "kdcast_version": getattr(module, "__version__", None) if module else None,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": "{} ({} cores), {}".format(platform.machine(), os.cpu_count(),
                                               platform.platform()),
        "scene": context.scene.name,
        "objects": len(state.arrays.objects) if state.arrays is not None else None,
        "export_seconds": state.export_seconds,
    }
    for key in STAT_KEYS:
        report[key] = stats.get(key)
    report["instancing"] = (None if not stats else
                            "two-level" if stats.get("instances") is not None else "flattened")
    report["instancing_setting"] = settings.instancing.lower()
    for key in INSTANCE_KEYS:
        report[key] = stats.get(key)
    report.update({
        "build_parameters": dict(state.build_settings) or None,
        "width": state.width,
        "height": state.height,
        "pixels": state.pixels,
        "fps_kdtree": state.fps_kdtree,
        "fps_brute": state.fps_brute,
        "render_seconds_kdtree": state.render_seconds_kdtree,
        "render_seconds_brute": state.render_seconds_brute,
        "speedup": (state.fps_kdtree / state.fps_brute
                    if state.fps_kdtree and state.fps_brute else None),
        "shading": shading_name(state.shading or settings.shading),
        "smooth_normals": bool(state.smooth_normals if state.smooth_normals is not None
                               else settings.smooth_normals),
        # None means "all cores": report the number that actually ran.
        "threads": _threads_run(module, threads),
        "view": state.view_source,
        # What the last preview traced, where not the session's tree itself.
        "render_route": state.render_route,
        # The last Cost render's per-pixel numbers (None after any other shading).
        "cost_view": state.cost,
        "sweep_steps": steps,
    })
    if steps_error:
        report["sweep_steps_error"] = steps_error
    return {key: _finite(value) for key, value in report.items()}


def _cell(value, digits=4):
    if value is None:
        return "—"
    if isinstance(value, float):
        return "{:.{}g}".format(value, digits)
    return str(value)


def to_markdown(report):
    """The report as a Markdown document."""
    lines = ["# kdcast report", "",
             "Scene **{}**, Blender {}, kdcast {}, {} — {}, {} thread(s).".format(
                 report.get("scene"), report.get("blender_version"),
                 _cell(report.get("kdcast_version")), report.get("date"),
                 report.get("machine"), _cell(report.get("threads"))), "",
             "## Tree", "", "| statistic | value |", "|---|---|"]
    for key in ("objects",) + STAT_KEYS + ("export_seconds", "instancing"):
        lines.append("| {} | {} |".format(key.replace("_", " "), _cell(report.get(key))))
    if report.get("instancing") == "two-level":
        for key in INSTANCE_KEYS:
            lines.append("| {} | {} |".format(key.replace("_", " "), _cell(report.get(key))))
        lines += ["", "A two-level tree: the nodes, leaves, references, depths and SAH cost are "
                      "its top level's (over the instances' boxes); the memory counts every mesh "
                      "tree once; triangles are the ones shown."]
    lines += ["", "## Preview", "",
              "{} × {} image, {} pixel(s) traced, {} shading{}.".format(
                  _cell(report.get("width")), _cell(report.get("height")),
                  _cell(report.get("pixels")), _cell(report.get("shading")),
                  ", smooth normals" if report.get("smooth_normals") else ""), "",
              *(["Traced through: {}.".format(report["render_route"]), ""]
                if report.get("render_route") else []),
              "| accelerator | seconds per frame | FPS |", "|---|---|---|",
              "| kd-tree | {} | {} |".format(_cell(report.get("render_seconds_kdtree")),
                                           _cell(report.get("fps_kdtree"))),
              "| none (linear list) | {} | {} |".format(_cell(report.get("render_seconds_brute")),
                                                      _cell(report.get("fps_brute")))]
    if report.get("speedup"):
        lines += ["", "The kd-tree is {:.1f}× faster than the linear list.".format(
            report["speedup"])]
    if report.get("cost_view"):
        lines += cost_view.markdown(report["cost_view"])
    lines += ["", "## Sweep steps (Wald & Havran 2006) in the source", ""]
    steps = report.get("sweep_steps")
    if steps:
        lines += ["| step | file | lines |", "|---|---|---|"]
        for name, where in steps.items():
            lines.append("| {} | `{}` | {}–{} |".format(name, where["file"], where["first_line"],
                                                     where["last_line"]))
    else:
        lines.append("Not available: {}".format(report.get("sweep_steps_error", "unknown")))
    return "\n".join(lines) + "\n"


def write_text(markdown):
    """Put ``markdown`` into the "kdcast Report" Text datablock (created when missing), read
    from its first line: the cursor at its start and every Text Editor showing it scrolled up."""
    text = bpy.data.texts.get(REPORT_TEXT_NAME) or bpy.data.texts.new(REPORT_TEXT_NAME)
    text.clear()
    text.write(markdown)  # leaves the cursor after the last line
    text.current_line_index = text.select_end_line_index = 0
    text.current_character = text.select_end_character = 0
    window_manager = getattr(bpy.context, "window_manager", None)
    for window in (window_manager.windows if window_manager is not None else ()):
        for area in window.screen.areas if window.screen is not None else ():
            if area.type == "TEXT_EDITOR" and area.spaces.active.text == text:
                area.spaces.active.top = 0
                area.tag_redraw()
    return text


def checked_path(path):
    """``path`` (Blender's // paths allowed) as an absolute path whose folder exists; a
    UserError naming the folder otherwise (kdcast never creates folders)."""
    path = bpy.path.abspath(path)
    folder = os.path.dirname(path)
    if os.path.isdir(path):
        raise UserError("Cannot write the report to '{}': it is a folder; add a file "
                        "name".format(path))
    if folder and not os.path.isdir(folder):
        raise UserError("Cannot write the report to '{}': the folder '{}' does not exist "
                        "(create it first, or choose a folder that exists)".format(path, folder))
    return path


def write_file(path, content):
    """Write ``content`` to ``path`` (checked_path); return the absolute path."""
    path = checked_path(path)
    try:
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(content)
    except OSError as exc:
        raise UserError("Cannot write the report to '{}': {}".format(path, exc)) from exc
    return path
