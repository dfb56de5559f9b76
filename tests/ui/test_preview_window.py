"""Ray-cast Preview in the real window: what the Image Editor shows (issue 13 item 5), Esc
during a render, and the items about renders that are slow (8) or large (11)."""

import os
import time

import numpy as np

from screen import Rect
from waiting import wait_for


def render_finished(window):
    state = window.call("session")
    return state["render_progress"] is None and (state["fps_kdtree"] or state["fps_brute"])


def press_preview(window, sidebar, timeout=120):
    sidebar.press("kdcast.render_preview")
    wait_for(lambda: render_finished(window), timeout=timeout, what="the preview render")


def press_preview_from_script(window):
    """Render as a script does (the sidebar is not on screen while the 3D Viewport shows an
    Image Editor)."""
    window.call("run_operator", "render_preview")
    wait_for(lambda: render_finished(window), timeout=120, what="the preview render")


def screen_point(view, x, y):
    """Screen pixel of image pixel (x, y) (y from the image's bottom row) in an Image Editor."""
    left, top, right, bottom = view["image_rect"]
    width, height = view["size"]
    return (left + (x + 0.5) * (right - left) / width,
            bottom - (y + 0.5) * (bottom - top) / height)


def test_image_editor_shows_the_stored_values_background_64(window, sidebar, shot):
    """The course framework showed the renderer's values straight: background 0.25 -> grey 64."""
    window.call("reset_scene", "the_scene")
    window.call("scene_settings", **{"render.resolution_percentage": 25})  # 480 x 270
    editor = window.call("show_image_editor")
    press_preview(window, sidebar)
    image = shot("image-editor")
    view = window.call("image_editor_view", editor)
    assert view["image"] == "kdcast Preview"
    region = Rect.of(view["region"])
    samples, background = [], []
    for x, y, r, g, b in window.call("image_samples"):
        sx, sy = screen_point(view, x, y)
        if region.left + 2 <= sx < region.right - 2 and region.top + 2 <= sy < region.bottom - 2:
            samples.append(((r, g, b), image[int(sy), int(sx)]))
            if (r, g, b) == (64, 64, 64):
                background.append(image[int(sy), int(sx)])
    assert len(background) >= 5, "no background of the preview in view to check"
    assert all(abs(int(c) - 64) <= 1 for pixel in background for c in pixel), \
        "the 0.25 background shows as {} instead of 64".format(tuple(background[0]))
    worst = max(abs(int(s) - int(d)) for stored, shown in samples for s, d in zip(stored, shown))
    assert worst <= 2, "the Image Editor shows values up to {} off the stored ones".format(worst)
    window.save(region.crop(image), "readme-preview-in-image-editor")
    if os.environ.get("KDCAST_UI_SCREENSHOTS"):  # the README's picture: a wide editor, fitted
        window.call("reset_scene", "the_scene")
        wide = window.call("show_image_editor", "VIEW_3D")
        press_preview_from_script(window)
        window.call("fit_image_editor", wide)
        window.pointer_away()
        picture = Rect.of(window.call("image_editor_view", wide)["region"]).crop(
            window.wait_until_still())
        window.call("reset_scene", "the_scene")  # the 3D Viewport comes back
        window.readme_shot(picture, "preview")


def test_preview_follows_the_scenes_output_size(window, sidebar):
    window.call("reset_scene", "the_scene")
    window.call("scene_settings", **{"render.resolution_x": 1920, "render.resolution_y": 1080,
                                     "render.resolution_percentage": 25})
    press_preview(window, sidebar)
    assert window.call("image")["size"] == [480, 270]


def test_default_material_is_not_washed_out(window, sidebar):
    window.call("reset_scene", "cube")
    window.call("scene_settings", **{"render.resolution_percentage": 25})  # 480 x 270
    window.call("settings", view="CAMERA")
    press_preview(window, sidebar)
    summary = window.call("image_bytes_summary")
    lit = summary["pixels"] - summary["background"]
    assert lit > 0.05 * summary["pixels"], "the camera does not see the cube"
    assert summary["white"] <= 0.05 * lit, "{:.0%} of the cube's pixels are pure white" \
                                           .format(summary["white"] / lit)


def slow_preview(window, goal, **settings):
    window.call("reset_scene", "goal", goal=goal)
    window.call("settings", accelerator="BRUTE", view="CAMERA", **settings)


def test_esc_cancels_a_running_preview(window, sidebar, shot):
    # ~24k triangles x 307,200 rays: many seconds, rendered without asking first (Ask Over 0)
    slow_preview(window, 20000, threads=1, resolution_x=640, resolution_y=480,
                 confirm_seconds=0.0)
    mark = window.log_mark()
    sidebar.press("kdcast.render_preview")
    state = wait_for(lambda: (lambda s: s if s["render_progress"] is not None or s["fps_brute"]
                              else None)(window.call("session")), timeout=30,
                     what="the preview to start")
    assert state["fps_brute"] is None, "the render ended before Esc could be pressed"
    shot("rendering", still=False)
    window.pointer_away()
    pressed = time.monotonic()
    window.key("Escape")
    wait_for(lambda: window.call("session")["render_progress"] is None, timeout=10,
             what="Esc to stop the preview", finding=True)
    assert time.monotonic() - pressed < 5
    state = window.call("session")
    assert state["fps_brute"] is None and window.call("image") is None  # nothing half-written
    assert "kdcast preview" not in window.call("threads")
    assert any("cancelled" in message for message in window.reports(mark))


def test_a_very_slow_render_asks_before_it_starts(window, sidebar, shot):
    # ~240k triangles, every one tested by each of the 1920 x 1080 rays: many minutes
    slow_preview(window, 200000)
    sidebar.press("kdcast.render_preview")
    try:
        predicted = wait_for(lambda: [item["text"] for item in window.call("panel_items")
                                      if "about" in item["text"]],
                             timeout=60, what="the prediction in the panel")
        time.sleep(2.0)
        shot("asks", still=False)  # the pointer stays: a dialog closes when it moves away
        state = window.call("session")
        assert state["render_progress"] is None, "the render started without a word"
        assert "min" in predicted[0] or " h " in predicted[0], predicted
    finally:
        window.pointer_away()
        window.key("Escape")
        wait_for(lambda: window.call("session")["render_progress"] is None, timeout=30,
                 what="the render to stop")


def test_image_editor_fits_a_large_preview(window, sidebar):
    window.call("reset_scene", "the_scene")
    window.call("settings", resolution_x=3840, resolution_y=2160, resolution_scale=0.1)
    editor = window.call("show_image_editor")
    press_preview(window, sidebar)
    window.wait_until_still()
    view = window.call("image_editor_view", editor)
    left, top, right, bottom = view["image_rect"]
    region = Rect.of(view["region"])
    assert region.left <= left and right <= region.right and region.top <= top \
        and bottom <= region.bottom, "the preview does not fit its Image Editor"
