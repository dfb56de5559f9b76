"""An instanced scene in the real window (issue 16): a geometry-nodes scatter of one pebble builds
a two-level tree, the panel says how many instances of how many meshes it holds, and the preview
through it shows what the flattened scene (Instancing: Off) shows.

Uses the window harness of this folder (issue 13): the ``window``, ``sidebar`` and ``shot``
fixtures and the in-Blender calls of in_blender.py.
"""

import numpy as np

from screen import Rect
from waiting import wait_for

INSTANCES = 20  # tests/blender/scenes.pebble_scatter: 4 x 5 pebbles


def rendered(window):
    state = window.call("session")
    return state["render_progress"] is None and state["fps_kdtree"]


def build_and_render(window, sidebar):
    """Build Tree, then Ray-cast Preview, both pressed in the sidebar; the session's stats."""
    window.call("forget_tree")
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], timeout=120, what="the tree")
    stats = window.call("session")["stats"]
    sidebar.press("kdcast.render_preview")
    wait_for(lambda: rendered(window), timeout=120, what="the preview render")
    return stats, np.array(window.call("image_rgb"))


def test_a_scatter_builds_a_two_level_tree_and_previews_like_its_flattened_scene(window, sidebar,
                                                                                 shot):
    window.call("reset_scene", "scatter")
    window.call("settings", view="CAMERA", resolution_x=160, resolution_y=120)
    editor = window.call("show_image_editor")
    stats, instanced = build_and_render(window, sidebar)

    # Each pebble is an instance of one stored mesh (the floor is one more instance of its own).
    assert stats["instances"] == INSTANCES + 1 and stats["meshes"] == 2, stats
    assert stats["triangles"] > stats["unique_triangles"], stats
    texts = [item["text"] for item in window.call("panel_items") if item["kind"] == "label"]
    assert "{} instances of {} meshes".format(stats["instances"], stats["meshes"]) in texts, texts
    assert "two-level tree" in " ".join(texts), texts

    # The Image Editor shows the render: the pebbles' green is on screen.
    screen_image = shot("scatter-preview")
    view = window.call("image_editor_view", editor)
    assert view["image"] == "kdcast Preview"
    picture = Rect.of(view["region"]).crop(screen_image).astype(int)
    green = (picture[..., 1] > picture[..., 0] + 40) & (picture[..., 1] > picture[..., 2] + 40)
    assert green.sum() > 200, "no green pebbles in the Image Editor"

    # Instancing: Off copies every pebble into one tree: the same picture.
    window.call("settings", instancing="OFF")
    flat_stats, flat = build_and_render(window, sidebar)
    assert flat_stats.get("instances") is None and flat_stats["triangles"] == stats["triangles"]
    assert instanced.shape == flat.shape == (120, 160, 3)
    differing = np.abs(instanced - flat).max(axis=-1)
    assert (differing > 2).mean() < 0.002, "{} pixels differ from the flattened scene's".format(
        int((differing > 2).sum()))
    assert (instanced != 64).any(axis=-1).mean() > 0.3  # the camera sees the scene
