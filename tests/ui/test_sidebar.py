"""The Kd-tree tab: it opens, its Build Tree button builds the tree of what the scene shows."""

from waiting import wait_for


def test_kdtree_tab_opens_with_its_buttons(window, sidebar, shot):
    window.call("reset_scene", "the_scene")
    shot("panel")
    region = sidebar.content()
    for idname in ("kdcast.build_tree", "kdcast.render_preview", "kdcast.select_triangle",
                   "kdcast.detect_collisions", "kdcast.show_boxes", "kdcast.write_report"):
        rect = sidebar.find(idname)
        assert rect is not None, "no {} button in the Kd-tree tab".format(idname)
        assert region.left <= rect.left and rect.right <= region.right


def test_build_tree_button_builds_the_visible_scene(window, sidebar, shot):
    scene = window.call("reset_scene", "the_scene")
    before = sidebar.look()
    mark = window.log_mark()
    sidebar.press("kdcast.build_tree")
    state = wait_for(lambda: (lambda s: s if s["has_tree"] else None)(window.call("session")),
                     what="the tree")
    assert state["stats"]["triangles"] == scene["triangles"]  # counted by Blender, not kdcast
    after = shot("built")
    assert (sidebar.content().crop(after) != sidebar.content().crop(before)).any(), \
        "the panel looks the same after the build"
    assert any("{} triangles".format(scene["triangles"]) in message.replace(",", "")
               for message in window.reports(mark))
