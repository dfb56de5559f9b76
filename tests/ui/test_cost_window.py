"""The Cost shading in the real window (issue 18): a student renders the GOAL scene's cost view,
reads the legend and the SAH costs in the Cost View panel, and gets the same numbers from
``kdcast_run.py --shading cost``.

Uses the window harness of this folder (issue 13): the ``window``, ``sidebar`` and ``shot``
fixtures and the in-Blender calls of in_blender.py.
"""

import json
import os
import re
import subprocess

import numpy as np

from conftest import REPO, blender_executable
from screen import Rect
from waiting import wait_for

GOAL = 10000
# viridis' two ends (kdcast.cost_colour_map()[0] and [-1]) as the screen shows them.
DARK_END = (68, 1, 84)
BRIGHT_END = (253, 231, 37)


def rendered(window):
    state = window.call("session")
    return state["render_progress"] is None and state["fps_kdtree"]


def near(image, colour, tolerance=3):
    """Where ``image`` (H, W, 3 uint8) shows ``colour``, give or take ``tolerance`` per channel."""
    return np.all(np.abs(image.astype(int) - np.array(colour)) <= tolerance, axis=-1)


def colour_map_index(image, tolerance=4):
    """Per pixel: the entry of kdcast's colour map it shows (-1: none within ``tolerance``)."""
    import kdcast
    table = np.rint(kdcast.cost_colour_map() * 255).astype(int)
    distance = np.abs(image.astype(int)[:, :, None, :] - table[None, None]).max(axis=-1)
    return np.where(distance.min(axis=-1) <= tolerance, distance.argmin(axis=-1), -1)


def numbers(text):
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", text)]


def headless_cost(out):
    """kdcast_run.py --shading cost on the same GOAL scene, camera and size: its cost_view."""
    completed = subprocess.run(
        [blender_executable(), "-b", "--factory-startup", "--python-exit-code", "1", "-P",
         os.path.join(REPO, "blender_scripts", "kdcast_run.py"), "--", "--out", out, "--goal",
         str(GOAL), "--shading", "cost", "--no-brute"],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-3000:]
    with open(os.path.join(out, "report.json"), encoding="utf-8") as handle:
        return json.load(handle)["cost_view"]


def test_the_goal_scenes_cost_view_reads_like_kdcast_run(window, sidebar, shot, tmp_path):
    window.call("reset_scene", "goal", goal=GOAL)
    # kdcast_run's preview: the scene camera, 640 x 480 (a custom size, as kdcast_run sets it:
    # the panel's default follows the scene's output size), nodes per pixel.
    window.call("settings", shading="COST", cost_counter="NODES", view="CAMERA",
                resolution_x=640, resolution_y=480, report_json_path=str(tmp_path / "window.json"))
    editor = window.call("show_image_editor")
    sidebar.press("kdcast.build_tree")
    wait_for(lambda: window.call("session")["has_tree"], timeout=120, what="the tree")
    sidebar.press("kdcast.render_preview")
    wait_for(lambda: rendered(window), timeout=120, what="the cost render")
    screen_image = shot("cost-view")

    # The Image Editor shows the cost view: both ends of the colour map are in the picture (the
    # preview image holds the values as they are shown: issue 13's 8-bit sRGB "kdcast Preview").
    view = window.call("image_editor_view", editor)
    assert view["image"] == "kdcast Preview"
    picture = Rect.of(view["region"]).crop(screen_image)
    # Shares of the image's own pixels: the editor fits the whole preview into its region, so its
    # flat background around the image (the region's most common grey) does not count.
    greys = picture[(picture.max(axis=-1) == picture.min(axis=-1))][:, 0]
    background = int(np.bincount(greys).argmax()) if len(greys) else -1
    shown = max(1, int((~near(picture, (background,) * 3, tolerance=0)).sum()))
    assert near(picture, DARK_END).sum() / shown > 0.01, "no dark (cheap) pixels in the Image Editor"
    assert near(picture, BRIGHT_END).sum() / shown > 0.001, \
        "no bright (costly) pixels in the Image Editor"

    # The sidebar shows the legend: a row of the colour map's colours, dark end left.
    panel = sidebar.region(fresh=True).crop(screen_image)
    index = colour_map_index(panel)
    dark, bright = (index >= 0) & (index < 40), index > 215
    assert dark.sum() >= 20 and bright.sum() >= 20, "no colour legend in the sidebar"
    assert np.nonzero(dark)[1].mean() < np.nonzero(bright)[1].mean(), \
        "the legend does not run from dark (left) to bright (right)"

    # What the Cost View panel says, as drawn.
    items = [item for item in window.call("panel_items") if item["panel"] == "Cost View"]
    texts = {item["text"] for item in items}
    assert "Nodes per pixel" in texts, texts
    mean = next(t for t in texts if t.startswith("Mean "))
    p99 = next(t for t in texts if t.startswith("99th pct "))
    predicted = next(t for t in texts if t.startswith("Predicted "))
    measured = next(t for t in texts if t.startswith("Measured "))

    # The window's own report (its Report panel lies below the fold: written by the operator),
    # and kdcast_run's.
    window.call("run_operator", "write_report")
    wait_for(lambda: os.path.isfile(tmp_path / "window.json"), what="the report file")
    with open(tmp_path / "window.json", encoding="utf-8") as handle:
        in_window = json.load(handle)["cost_view"]
    headless = headless_cost(str(tmp_path / "headless"))
    for key in ("counter", "range", "mean", "p99", "max", "pixels", "entered", "sah_predicted",
                "sah_measured"):
        assert in_window[key] == headless[key], (key, in_window[key], headless[key])
    # The panel's numbers are those numbers, rounded to three digits.
    legend = [item["text"] for item in items if item["kind"] == "operator"][:2]
    assert np.allclose([float(x) for x in legend], headless["range"], rtol=5e-3, atol=0.05), legend
    for text, value in ((mean, headless["mean"]), (p99, headless["p99"]),
                        (predicted, headless["sah_predicted"]), (measured, headless["sah_measured"])):
        assert np.isclose(numbers(text)[-1], value, rtol=5e-3, atol=0.05), (text, value)
