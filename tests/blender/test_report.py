"""Report: the Text datablock, JSON and Markdown hold the session's numbers and code locations."""

import json

import bpy
import pytest

import scenes
from conftest import require_feature

REQUIRED = ("blender_version", "triangles", "nodes", "leaves", "min_depth", "max_depth",
            "build_seconds", "pixels", "fps_kdtree", "fps_brute", "shading", "threads",
            "sweep_steps")


def test_report_after_build_and_both_renders(addon, kdcast, tmp_path):
    require_feature(addon, "render")
    scenes.the_scene()
    settings = bpy.context.scene.kdcast
    settings.resolution_x, settings.resolution_y, settings.shading = 40, 30, "SHADOWS"
    bpy.ops.kdcast.render_preview()
    settings.accelerator = "BRUTE"
    bpy.ops.kdcast.render_preview()
    (tmp_path / "out").mkdir()
    json_path, md_path = tmp_path / "out" / "report.json", tmp_path / "report.md"
    assert bpy.ops.kdcast.write_report(json_path=str(json_path),
                                       markdown_path=str(md_path)) == {"FINISHED"}
    report = json.loads(json_path.read_text())
    assert set(REQUIRED) <= set(report)
    state = addon.session.state()
    for key in ("triangles", "nodes", "leaves", "min_depth", "max_depth", "build_seconds", "sah_cost",
                "expected_nodes", "expected_tests"):
        assert report[key] == state.stats[key]
    assert report["blender_version"] == bpy.app.version_string
    assert report["pixels"] == 1200 and report["shading"] == "shadows"
    assert report["threads"] == kdcast.hardware_threads()  # threads = 0: all cores
    assert report["fps_kdtree"] == pytest.approx(state.fps_kdtree)
    assert report["fps_brute"] == pytest.approx(state.fps_brute)
    steps = kdcast.sweep_steps()
    assert report["sweep_steps"] == {
        name: {"file": f, "first_line": a, "last_line": b} for name, (f, a, b) in steps.items()}
    markdown = md_path.read_text()
    assert bpy.data.texts["kdcast Report"].as_string().strip() == markdown.strip()
    assert "| triangles | {} |".format(report["triangles"]) in markdown
    for name, (path, first, last) in steps.items():
        assert "| {} | `{}` | {}–{} |".format(name, path, first, last) in markdown


def test_report_builds_the_tree_when_missing(addon, kdcast):
    scenes.cube()
    assert bpy.ops.kdcast.write_report() == {"FINISHED"}
    report = addon.report.build_report(bpy.context)
    assert report["triangles"] == 12 and report["fps_kdtree"] is None
    assert "kdcast Report" in bpy.data.texts


def test_empty_scene_still_writes_a_report(addon, tmp_path):
    path = tmp_path / "empty.json"
    assert bpy.ops.kdcast.write_report(json_path=str(path)) == {"FINISHED"}
    report = json.loads(path.read_text())
    assert report["triangles"] is None and report["fps_kdtree"] is None
    assert "kdcast Report" in bpy.data.texts


def test_unwritable_path_is_a_clear_error(addon, tmp_path):
    scenes.cube()
    (tmp_path / "taken").mkdir()
    with pytest.raises(RuntimeError, match="Cannot write the report"):
        bpy.ops.kdcast.write_report(json_path=str(tmp_path / "taken"))


def test_a_folder_that_does_not_exist_is_refused_and_never_made(addon, tmp_path):
    scenes.cube()
    path = tmp_path / "no" / "such" / "report.json"
    with pytest.raises(RuntimeError, match="folder .* does not exist"):
        bpy.ops.kdcast.write_report(json_path=str(path))
    assert not (tmp_path / "no").exists()


def test_the_report_text_reads_from_its_first_line(addon):
    scenes.cube()
    assert bpy.ops.kdcast.write_report() == {"FINISHED"}
    text = bpy.data.texts["kdcast Report"]
    assert len(text.lines) > 10
    assert (text.current_line_index, text.current_character) == (0, 0)
    assert (text.select_end_line_index, text.select_end_character) == (0, 0)


def test_report_threads_follow_the_setting(addon, kdcast):
    scenes.cube()
    bpy.context.scene.kdcast.threads = 1
    bpy.ops.kdcast.build_tree()
    assert addon.report.build_report(bpy.context)["threads"] == 1
