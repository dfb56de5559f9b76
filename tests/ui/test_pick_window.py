"""Select Triangle in the real window (issue 13 items 2 and 6): the button waits for a click in
the viewport, the face picked is the one under the click (by Blender's own ray cast), and the
pick's overlay shows orange in Solid shading."""

import numpy as np

import screen
from viewport import Viewport, colour_match
from waiting import wait_for

PICK_ORANGE = (1.0, 0.55, 0.0)


def facing_polygon(window, name):
    """The polygon of ``name`` that faces the viewer most squarely, and its screen position."""
    eye = np.array(window.call("view_eye"))
    best = max(window.call("polygon_centres", name),
               key=lambda p: np.dot(p["normal"], (eye - p["centre"]) /
                                    np.linalg.norm(eye - p["centre"])))
    return best, window.call("project", [best["centre"]])[0]


def staged(window, sidebar):
    window.call("reset_scene", "the_scene")
    # From above and close: the floor fills the view, also behind the sidebar's buttons.
    window.call("set_view", rotation=(35.0, 0.0, 20.0), location=(-2.0, 1.0, 0.0), distance=6.0)
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], what="the tree")


def test_select_triangle_waits_for_a_click(window, sidebar, shot):
    staged(window, sidebar)
    button = sidebar.find("kdcast.select_triangle")
    behind = window.call("ray_under", *button.centre)
    if not behind:  # the set-up's fault, not a finding: the floor must lie behind the button
        raise RuntimeError("nothing behind the Select Triangle button to pick by mistake")
    before = window.call("objects")
    sidebar.press("kdcast.select_triangle")
    window.pointer_away()
    window.sync()
    shot("waiting")
    state = window.call("session")
    assert state["last_pick"] is None, "picked {} before any click in the viewport".format(
        state["last_pick"]["object"])
    assert window.call("objects") == before, "the selection changed before the click"
    window.key("Escape")
    # Esc ended the wait: a click in the viewport now is Blender's own select, not a pick.
    polygon, (x, y) = facing_polygon(window, "Box")
    window.click(x, y)
    window.sync()
    assert window.call("session")["last_pick"] is None, "Esc did not end Select Triangle"


def test_right_click_cancels_and_clicks_on_the_sidebar_are_not_picks(window, sidebar, shot):
    staged(window, sidebar)
    button = sidebar.press("kdcast.select_triangle")
    window.click(*button.centre)  # the sidebar overlaps the viewport: still not a pick
    window.sync()
    assert window.call("session")["last_pick"] is None, "a click on the sidebar picked"
    left, _, _, bottom = window.call("viewport_rect")
    window.click(left + 80, bottom - 30, button=3)  # right-click over empty space cancels
    polygon, (x, y) = facing_polygon(window, "Box")
    window.click(x, y)
    window.sync()
    assert window.call("session")["last_pick"] is None, "right-click did not cancel"


def test_the_picked_face_is_the_one_under_the_click(window, sidebar, shot):
    staged(window, sidebar)
    polygon, (x, y) = facing_polygon(window, "Box")
    expected = window.call("ray_under", x, y)  # Blender's own ray cast, not kdcast's
    assert expected and expected["object"] == "Box"
    sidebar.press("kdcast.select_triangle")
    window.click(x, y)
    wait_for(lambda: window.call("session")["last_pick"], timeout=10, what="a pick",
             finding=True)
    shot("picked")
    pick = window.call("session")["last_pick"]
    assert (pick["object"], pick["polygon"]) == (expected["object"], expected["polygon"])
    assert window.call("mesh_selection", "Box") == [expected["polygon"]]
    # Selecting the face is kdcast's own change: the tree and the pick stay current.
    assert window.call("session")["out_of_date"] is None
    assert window.call("overlays") == ["kdcast Picked Triangle"]


def test_clear_pick_removes_the_highlight(window, sidebar, shot):
    staged(window, sidebar)
    polygon, (x, y) = facing_polygon(window, "Box")
    sidebar.press("kdcast.select_triangle")
    window.click(x, y)
    wait_for(lambda: window.call("session")["last_pick"], timeout=10, what="a pick")
    sidebar.press("kdcast.clear_pick")
    wait_for(lambda: not window.call("overlays"), timeout=10, what="the highlight to go",
             finding=True)
    shot("cleared")
    assert window.call("session")["last_pick"] is None


def test_pick_overlay_is_orange_in_solid_shading(window, sidebar, shot):
    staged(window, sidebar)
    polygon, (x, y) = facing_polygon(window, "Box")
    eye = np.array(window.call("view_eye"))
    direction = np.array(polygon["centre"]) - eye
    window.call("pick_with_ray", eye.tolist(), direction.tolist())
    image = shot("overlay")
    pick = window.call("session")["last_pick"]
    assert pick and pick["object"] == "Box"
    viewport = Viewport(window)
    centres = window.call("polygon_triangle_centres", "Box", [pick["polygon"]])
    points = [p for p in window.call("project", centres) if p and viewport.clear(*p)]
    assert points, "the picked triangle is not in view"
    picked = window.call("session")["last_pick"]["triangle"]
    # The overlay holds just the picked triangle: one of the polygon's triangle centres is it.
    shown = colour_match(screen.nearest_pixels(image, points, radius=2), PICK_ORANGE)
    assert shown.any(), "no orange where the picked triangle {} projects".format(picked)
