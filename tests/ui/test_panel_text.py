"""What the Kd-tree panels say and how (issue 13 items 7, 9, 10, 11 and the K_T / K_I range).

Labels cut short (item 7) are found on the screen: at the default sidebar width every row must
show exactly the glyphs it shows in a sidebar 400 pixels wider, where nothing is cut. The other
checks read what the panels draw (a recording layout inside the window's Blender) and the
settings' RNA, which is what Blender shows in the panel and its tooltips.
"""

import re

import screen
from screen import Rect
from waiting import wait_for

WIDER = 400


def with_results(window, sidebar):
    """The scene with a tree, a preview, a pick and a collision: every result label shows."""
    window.call("reset_scene", "the_scene")
    window.call("move", "Ball", (1.0, -0.3, 0.6))
    window.call("settings", resolution_x=64, resolution_y=48)
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], what="the tree")
    window.call("run_operator", "render_preview")
    window.call("pick_with_ray", [0.0, -7.0, 4.0], [0.0, 7.0, -3.5])
    window.call("select", ["Ball"], active="Ball")
    window.call("run_operator", "detect_collisions")


def cut_rows(window, sidebar, shot, name, open_panels=True):
    """Screen rows of the panels whose text differs between the sidebar's default width and a
    sidebar WIDER pixels wider (with every panel open), and the default screenshot.

    The view turns to the empty sky first: the sidebar's margins let the viewport through.
    (Hiding the objects instead would change the scene, and mark the panel's results out of
    date.)
    """
    window.call("set_view", rotation=(175.0, 0.0, 0.0), location=(0.0, 0.0, 50.0), distance=5.0)
    if open_panels:
        sidebar.open_all()
    region = sidebar.region(fresh=True)
    narrow = shot(name + "-default")
    default = sidebar.panel_area(narrow)
    wide_region = sidebar.resize(WIDER)
    try:
        wide = shot(name + "-wider")
        wide_area = sidebar.panel_area(wide)
        rows = screen.glyph_rows(default.crop(narrow))
        wide_rows = {(top, bottom): glyphs for top, bottom, glyphs in screen.glyph_rows(
            Rect(wide_area.left, default.top, wide_area.right, default.bottom).crop(wide))}
    finally:
        sidebar.resize(-(wide_region.width - region.width))
    cut = [default.top + top for top, bottom, glyphs in rows
           if wide_rows.get((top, bottom)) != glyphs]
    return cut, narrow


def test_label_check_tells_cut_rows_from_whole_ones_on_blenders_own_tabs(window, sidebar, shot):
    """The instrument itself, on Blender's own panels at the default width: the Tool tab's
    default panels fit (nothing found), the View tab cuts "Focal Len…", "Lock to O…" (found)."""
    window.call("reset_scene", "the_scene")
    tool, view = sidebar.tabs()[:2]  # with no active object: Tool, View, Kd-tree
    try:
        sidebar.open_tab(tool)
        cut, _ = cut_rows(window, sidebar, shot, "tool-tab", open_panels=False)
        assert not cut, "Tool tab rows at y={} differ from a wider sidebar".format(cut)
        sidebar.open_tab(view)
        cut, _ = cut_rows(window, sidebar, shot, "view-tab", open_panels=False)
        assert len(cut) >= 3, "the View tab's cut labels went unnoticed (found {})".format(cut)
    finally:
        sidebar.open()


def test_no_label_is_cut_at_the_default_sidebar_width(window, sidebar, shot):
    with_results(window, sidebar)
    cut, image = cut_rows(window, sidebar, shot, "kdtree-tab")
    readme = sidebar.region().crop(image)
    window.save(readme, "readme-panel-with-results")
    window.readme_shot(readme, "panel")
    if cut:
        marked = image.copy()
        content = sidebar.content()
        for y in cut:
            marked[y:y + 2, content.left:content.right] = (255, 0, 255)
        window.save(marked, "kdtree-tab-cut-rows")
    assert not cut, "{} rows of the Kd-tree tab show less text than in a wider sidebar " \
                    "(marked in kdtree-tab-cut-rows.png)".format(len(cut))


def settings_by_name(window):
    return {p["identifier"]: p for p in window.call("setting_properties")}


# A paper or its authors, a formula, a symbol from the paper, a pointer to the README or to
# the course: what a developer writes down, not what the setting does for the user.
DEVELOPER_WORDS = re.compile(r"README|log2|round\(|\^|\bLambda\b|\bK_[TI]\b|\bSAH\b|Wald|Havran|"
                             r"Woop|Benthin|Moller|Möller|Trumbore|course", re.IGNORECASE)


def test_tooltips_say_what_a_setting_does_for_the_user(window, sidebar):
    texts = []
    for prop in window.call("setting_properties"):
        texts.append((prop["identifier"], prop["description"]))
        texts += [("{}.{}".format(prop["identifier"], item), description)
                  for item, _, description in prop.get("items", [])]
    texts += list(window.call("operator_descriptions").items())
    notes = {name: text for name, text in texts if DEVELOPER_WORDS.search(text)}
    assert not notes, "tooltips with papers, formulas or pointers to the README: {}".format(notes)


def test_preset_tooltips_match_what_the_presets_set(window, sidebar):
    items = {item: description for item, _, description in
             settings_by_name(window)["preset"]["items"]}
    intersectors = {identifier: name for identifier, name, _ in
                    settings_by_name(window)["intersector"]["items"]}
    named = {"WATERTIGHT": ["watertight"], "FAST": ["moller", "möller", "trumbore", "fast"],
             "FLOAT64": ["double", "float64"]}
    for preset in ("DRAFT", "BALANCED", "EXACT"):
        chosen = window.call("preset", preset.lower())["render"]["intersector"].upper()
        text = items[preset].lower()
        for other, words in named.items():
            assert other == chosen or not any(word in text for word in words), \
                "the {} tooltip names the {} intersector, but {} sets {}".format(
                    preset.title(), intersectors[other], preset.title(), intersectors[chosen])


def panel_labels(window):
    return [item["text"] for item in window.call("panel_items") if item["kind"] == "label"]


def test_counts_have_thousands_separators(window, sidebar):
    window.call("reset_scene", "goal", goal=1000)  # 1,210 triangles
    window.call("settings", resolution_x=64, resolution_y=48)
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], what="the tree")
    window.call("run_operator", "render_preview")
    labels = " ".join(panel_labels(window))
    bare = re.findall(r"(?<![\d.,])\d{4,}(?![\d.,])", labels)
    assert not bare, "numbers without thousands separators: {}".format(bare)


def test_build_time_reads_the_same_in_the_panel_and_the_info_line(window, sidebar):
    window.call("reset_scene", "the_scene")
    mark = window.log_mark()
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], what="the tree")
    pattern = re.compile(r"[Bb]uilt in (\S+ \S+)")
    panel = [m.group(1) for text in panel_labels(window) for m in [pattern.search(text)] if m]
    info = [m.group(1) for text in window.reports(mark) for m in [pattern.search(text)] if m]
    assert panel and info
    assert panel[0] == info[0], "panel: {!r}, Info line: {!r}".format(panel[0], info[0])


def test_no_linear_list_row_without_a_linear_list_render(window, sidebar):
    window.call("reset_scene", "the_scene")
    window.call("settings", resolution_x=64, resolution_y=48)
    window.call("run_operator", "render_preview")
    rows = [text for text in panel_labels(window) if "linear list" in text.lower()]
    assert not rows, "shown without a linear-list render: {}".format(rows)


def test_every_setting_is_drawn_with_property_split(window, sidebar):
    window.call("reset_scene", "the_scene")
    props = [item for item in window.call("panel_items") if item["kind"] == "prop"
             and not item["toggle"] and item["type"] != "BOOLEAN"]
    unsplit = sorted({item["name"] for item in props if not item["split"]})
    assert not unsplit, "settings drawn without use_property_split: {}".format(unsplit)


def test_settings_show_no_keyframe_dots(window, sidebar):
    animatable = sorted(p["identifier"] for p in window.call("setting_properties")
                        if p["animatable"])
    assert not animatable, "animatable (a keyframe dot in the panel): {}".format(animatable)


def test_threads_comes_before_the_build_results(window, sidebar):
    window.call("reset_scene", "the_scene")
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], what="the tree")
    items = window.call("panel_items")
    main = items[0]["panel"]
    order = [(i, item) for i, item in enumerate(items) if item["panel"] == main]
    threads = [i for i, item in order if item["name"] == "threads"]
    results = [i for i, item in order if item["kind"] == "label" and "triangles" in item["text"]]
    assert results
    assert not threads or threads[0] < results[0], "Threads is drawn below the tree's results"


def test_boxes_on_an_empty_scene_say_what_is_missing(window, sidebar):
    window.call("reset_scene", "empty")
    mark = window.log_mark()
    sidebar.press("kdcast.show_boxes")
    messages = wait_for(lambda: window.reports(mark), what="the error message")
    assert not any("trace" in m.lower() for m in messages), messages


BUILD_RANGES = ("traversal_cost", "intersection_cost", "empty_bonus", "max_depth", "leaf_size")


def test_every_build_setting_the_panel_allows_builds(window, sidebar):
    window.call("reset_scene", "cube")
    refused = window.call("build_at_setting_extremes", list(BUILD_RANGES))
    assert not refused, "the panel allows values the build refuses: {}".format(refused)
