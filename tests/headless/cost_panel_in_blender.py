"""What the Cost View panel shows for the GOAL scene, the way a user gets there (`blender -b`).

    blender -b --factory-startup -P tests/headless/cost_panel_in_blender.py -- OUT.json GOAL WIDTH HEIGHT COUNTER

Builds the GOAL scene, sets the preview's settings as a user would in the panel (Shading Cost, the
counter, the scene camera, the size), presses Build Tree and Render Preview, then draws the Cost
View panel into a recording layout and writes what it shows (every label and button text, in
order) with the session's cost numbers to OUT.json. None of kdcast_run.py's code runs here, so
test_kdcast_run.py can check that the panel and kdcast_run.py --shading cost say the same.
"""

import json
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(os.path.dirname(os.path.dirname(HERE)), "blender_scripts")
sys.path[:0] = [SCRIPTS, os.path.join(os.path.dirname(HERE), "blender")]

import addon_loader  # noqa: E402
import goal_scene  # noqa: E402
from recording_layout import draw_panel  # noqa: E402  (tests/blender/recording_layout.py)


def main():
    out, goal, width, height, counter = sys.argv[sys.argv.index("--") + 1:]
    addon = addon_loader.load_addon(os.path.dirname(SCRIPTS))
    goal_scene.build_goal_scene(int(goal))
    settings = bpy.context.scene.kdcast
    settings.shading, settings.cost_counter = "COST", counter.upper()
    settings.view = "CAMERA"
    settings.resolution_x, settings.resolution_y = int(width), int(height)
    for operator in (bpy.ops.kdcast.build_tree, bpy.ops.kdcast.render_preview):
        if operator() != {"FINISHED"}:
            raise RuntimeError("{} did not finish".format(operator.idname()))
    panel = addon.ui.KDCAST_PT_cost_view
    if not panel.poll(bpy.context):
        raise RuntimeError("the Cost View panel does not show with Shading: Cost")
    log = [{"kind": entry["kind"], "text": entry["text"]} for entry in draw_panel(panel, [])
           if entry["kind"] == "operator" or entry["kind"] in {"label", "prop"} and entry["text"]]
    state = addon.session.state()
    with open(out, "w", encoding="utf-8") as handle:
        json.dump({"panel": log, "cost": state.cost,
                   "nodes_sum": int(state.cost_counts.nodes.sum()),
                   "tests_sum": int(state.cost_counts.tests.sum())}, handle)


main()
