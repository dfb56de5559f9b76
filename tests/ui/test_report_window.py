"""Write Report in the real window: the Text and the JSON hold the tree just built; items 4 and
11 of issue 13 (a stale report, the Text scrolled to its end, a folder made without asking)."""

import json
import os

from issue13 import known
from waiting import wait_for


def built(window, sidebar, json_path=None):
    scene = window.call("reset_scene", "the_scene")
    if json_path:
        window.call("settings", report_json_path=json_path)
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], what="the tree")
    return scene


def press_write_report(window, sidebar):
    mark = window.log_mark()
    sidebar.press("kdcast.write_report")
    wait_for(lambda: window.reports(mark), what="the report's message")
    return window.reports(mark)


def test_write_report_writes_the_text_and_the_json(window, sidebar, tmp_path, shot):
    path = str(tmp_path / "report.json")
    scene = built(window, sidebar, json_path=path)
    press_write_report(window, sidebar)
    shot("written")
    text = window.call("text")
    assert text is not None and str(scene["triangles"]) in text["body"].replace(",", "")
    with open(path) as handle:
        report = json.load(handle)
    assert report["triangles"] == scene["triangles"]


def test_report_text_opens_at_its_first_line(window, sidebar, shot):
    built(window, sidebar)
    window.call("show_text_editor")
    press_write_report(window, sidebar)
    shot("text-editor")
    text = window.call("text")
    assert text["current_line"] == 0, "the report opens at line {} of {}".format(
        text["current_line"] + 1, text["lines"])
    assert all(editor["top"] == 0 for editor in text["editors"])


def test_report_of_an_emptied_scene_is_not_the_old_tree(window, sidebar, tmp_path):
    path = str(tmp_path / "report.json")
    scene = built(window, sidebar, json_path=path)
    window.pointer_away()  # keys go to the area under the pointer: the 3D Viewport
    window.key("a", "Delete")
    wait_for(lambda: not [o for o in window.call("objects") if not o["owned"]],
             what="the objects to go")
    messages = press_write_report(window, sidebar)
    with open(path) as handle:
        report = json.load(handle)
    assert report["triangles"] != scene["triangles"], \
        "the report of the empty scene has the deleted scene's {} triangles".format(
            report["triangles"])
    assert report["triangles"] is None and report["nodes"] is None
    assert any("no visible mesh triangles" in m for m in messages), messages


def test_report_into_a_missing_folder_is_refused(window, sidebar, tmp_path):
    folder = tmp_path / "no" / "such" / "folder"
    built(window, sidebar, json_path=str(folder / "report.json"))
    messages = press_write_report(window, sidebar)
    assert not os.path.exists(str(tmp_path / "no")), \
        "Write Report created {} without asking".format(folder)
    assert any("folder" in m.lower() or "directory" in m.lower() for m in messages)
