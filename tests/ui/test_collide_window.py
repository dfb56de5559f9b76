"""Detect Collisions in the real window: the triangles found are those Blender's own BVH finds,
their highlight shows red in Solid shading (issue 13 item 6), and it does not outlive the scene
(item 4)."""

import numpy as np

import screen
from viewport import Viewport, colour_match
from waiting import wait_for

COLLISION_RED = (1.0, 0.1, 0.1)


def ball_in_the_floor(window, sidebar):
    """The green ball sunk 0.1 into the floor and made active with a click on it."""
    window.call("reset_scene", "the_scene")
    window.call("move", "Ball", (1.0, -0.3, 0.6))
    window.call("set_view", rotation=(50.0, 0.0, 25.0), location=(0.5, -0.3, 0.4), distance=7.0)
    (x, y), = window.call("project", [[1.0, -0.3, 0.6]])
    window.click(x, y)  # a plain click in the viewport selects the ball and makes it active
    wait_for(lambda: any(o["name"] == "Ball" and o["active"] for o in window.call("objects")),
             what="the ball to become active")
    sidebar.press("kdcast.detect_collisions")
    return wait_for(lambda: window.call("session")["last_collision"], what="the collision result")


def test_detected_triangles_are_blenders_own_overlaps_and_show_red(window, sidebar, shot):
    result = ball_in_the_floor(window, sidebar)
    image = shot("collisions")
    expected = window.call("overlapping_triangles", "Ball", "Floor")  # mathutils.bvhtree
    if not expected["polygons"]:
        raise RuntimeError("the ball does not cross the floor: the set-up is wrong")
    assert result["object"] == "Ball"
    assert result["polygons"] == {"Floor": expected["polygons"]}
    assert result["count"] == len(expected["centres"])
    viewport = Viewport(window)
    points = [p for p in window.call("project", expected["centres"]) if p and viewport.clear(*p)]
    assert points, "the highlighted floor triangles are out of view"
    red = colour_match(screen.nearest_pixels(image, points, radius=2), COLLISION_RED)
    assert red.mean() >= 0.9, "red at only {} of {} highlighted triangles".format(
        sum(red), len(red))


def test_deleting_everything_takes_the_results_with_it(window, sidebar, shot):
    ball_in_the_floor(window, sidebar)
    panel_before = sidebar.content().crop(sidebar.look())
    viewport = Viewport(window)
    window.move(*viewport.rect.centre)
    window.key("a", "Delete")  # select all, delete: what a person does to start over
    wait_for(lambda: not [o for o in window.call("objects") if not o["owned"]],
             what="the objects to go")
    image = shot("after-delete")
    left = [o["name"] for o in window.call("objects") if o["visible"]]
    assert not left, "still in the viewport after deleting everything: {}".format(left)
    assert (sidebar.content().crop(image) != panel_before).any(), \
        "the panel still shows the old tree and collision as if they were current"
    texts = window.call("panel_texts")
    assert any(t.startswith("Out of date") for t in texts), texts
    assert window.call("session")["last_collision"] is None
