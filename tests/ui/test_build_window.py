"""Build Tree on a scene big enough to take seconds (issue 13 item 3): the window keeps drawing
and answering while it builds, shows progress, and Esc cancels the build.

~1.2M triangles built on one thread: several seconds even on a fast machine, so a frozen window
cannot pass unnoticed, and little enough memory for CI.
"""

import time

import pytest

from waiting import wait_for

GOAL = 1_000_000


@pytest.fixture(scope="module")
def big_scene(window, sidebar):
    window.call("reset_scene", "goal", goal=GOAL, timeout=300)
    window.call("settings", threads=1)
    window.call("set_view", rotation=(60.0, 0.0, 30.0), location=(0.0, 0.0, 0.5), distance=20.0)
    window.wait_until_still(timeout=60)
    return window


def fresh_build(window, sidebar):
    """Forget the last tree (as after a change in the scene) and press Build Tree."""
    window.call("forget_tree")
    window.wait_until_still(timeout=60)
    sidebar.press("kdcast.build_tree")
    return time.monotonic()


def wait_until_answering(window, timeout=300):
    deadline = time.monotonic() + timeout
    while not window.responds_within(5.0):
        if time.monotonic() > deadline:
            raise RuntimeError("Blender has not answered for {} s".format(timeout))


def test_window_answers_and_shows_progress_while_building(big_scene, sidebar, shot):
    window = big_scene
    fresh_build(window, sidebar)
    try:
        time.sleep(0.5)
        answered = window.responds_within(1.5)
        state = window.call("session", timeout=300) if answered else None
        assert answered and not state["has_tree"], \
            "Blender did not answer while the tree was building"
        first = shot("building-1", still=False)
        time.sleep(1.5)
        second = shot("building-2", still=False)
        still_building = not window.call("session")["has_tree"]
        assert still_building and (first != second).any(), \
            "the screen showed no progress during the build"
        assert any(t.startswith("Building the tree") for t in window.call("panel_texts")), \
            "the panel does not show the build's progress"
    finally:
        wait_until_answering(window)
        wait_for(lambda: window.call("session")["has_tree"], timeout=300,
                 what="the build to end")


def test_esc_cancels_a_build(big_scene, sidebar, shot):
    window = big_scene
    mark = window.log_mark()
    pressed = fresh_build(window, sidebar)
    time.sleep(1.0)
    window.pointer_away()
    escaped = time.monotonic()
    window.key("Escape")
    wait_until_answering(window)
    wait_for(lambda: window.call("session")["build_progress"] is None, timeout=10,
             what="Esc to stop the build", finding=True)
    stopped = time.monotonic() - escaped
    shot("after-esc")
    assert not window.call("session")["has_tree"], "the build ran to its end despite Esc"
    assert stopped < 2.5, "the build took {:.1f} s to stop after Esc".format(stopped)
    assert time.monotonic() - pressed < 30
    assert any("cancel" in message.lower() for message in window.reports(mark))


def press_preview_of_a_stale_tree(window, sidebar):
    """A small preview that renders without asking, of the big scene with its tree forgotten."""
    window.call("settings", confirm_seconds=0.0)
    window.call("scene_settings", **{"render.resolution_x": 160, "render.resolution_y": 120,
                                     "render.resolution_percentage": 100})
    window.call("forget_tree")
    window.wait_until_still(timeout=60)
    sidebar.press("kdcast.render_preview")


def test_a_preview_builds_a_stale_tree_in_the_background_first_then_renders(big_scene, sidebar):
    window = big_scene
    mark = window.log_mark()
    press_preview_of_a_stale_tree(window, sidebar)
    try:
        time.sleep(0.5)
        answered = window.responds_within(1.5)
        state = window.call("session", timeout=300) if answered else None
        assert answered and state["build_progress"] is not None, \
            "Blender did not answer while the preview's tree was building"
        assert any(t.startswith("Building the tree") for t in window.call("panel_texts")), \
            "the panel does not show the build's progress"
    finally:
        wait_until_answering(window)
        state = wait_for(lambda: (lambda s: s if s["fps_kdtree"] or s["render_progress"] is None
                                  and s["build_progress"] is None else None)(
            window.call("session")), timeout=300, what="the preview after the build")
    assert state["fps_kdtree"], "no preview after the build: {}".format(window.reports(mark))
    assert state["has_tree"] and state["build_progress"] is None
    assert window.call("image")["size"] == [160, 120]
    assert any(message.startswith("kdcast preview:") for message in window.reports(mark))


def test_esc_during_a_previews_build_cancels_the_preview_too(big_scene, sidebar):
    window = big_scene
    mark = window.log_mark()
    press_preview_of_a_stale_tree(window, sidebar)
    time.sleep(1.0)
    window.pointer_away()
    window.key("Escape")
    wait_until_answering(window)
    wait_for(lambda: window.call("session")["build_progress"] is None, timeout=10,
             what="Esc to stop the build", finding=True)
    time.sleep(1.0)  # a render started after the build would show by now
    state = window.call("session")
    assert not state["has_tree"] and state["render_progress"] is None and not state["fps_kdtree"]
    assert any("cancel" in message.lower() for message in window.reports(mark))
