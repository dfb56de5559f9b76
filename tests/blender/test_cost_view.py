"""The preview's Cost shading inside Blender: the image and counts are kdcast.render's cost view of
the exported arrays, the session keeps the numbers the Cost View panel and the report show, and
the panel draws them (into a recording layout: `blender -b` has no real UI)."""

import bpy
import numpy as np
import pytest

from recording_layout import draw_panel
from test_preview import (HEIGHT, WIDTH, camera_matrices, displayed, preview_pixels,  # noqa: F401
                          render_scene)


def draw_cost_panel(addon):
    panel = addon.ui.KDCAST_PT_cost_view
    assert panel.poll(bpy.context)
    return draw_panel(panel, [])


def direct_cost_render(addon, kdcast, objects, **kwargs):
    arrays = addon.session.state().arrays
    scene = kdcast.Scene(arrays.vertices, arrays.triangles)
    tree = addon.session.state().tree
    view_inverse, projection_inverse = camera_matrices(objects["camera"], WIDTH, HEIGHT)
    image, _, counts = kdcast.render(scene, tree, view_inverse, projection_inverse, WIDTH, HEIGHT,
                                     np.array(objects["light"].location), shading="cost",
                                     return_counts=True, **kwargs)
    return image, counts


@pytest.mark.parametrize("counter", ["NODES", "TESTS", "SAH"])
def test_the_cost_preview_is_kdcast_cost_view(addon, kdcast, render_scene, counter):  # noqa: F811
    settings = bpy.context.scene.kdcast
    settings.shading, settings.cost_counter = "COST", counter
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    state = addon.session.state()
    image, counts = direct_cost_render(addon, kdcast, render_scene, cost=counter.lower())
    # The preview holds 8-bit values (test_preview.displayed): the cost colours rounded.
    np.testing.assert_allclose(preview_pixels()[..., :3], displayed(image), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(state.cost_counts.nodes, counts.nodes)
    np.testing.assert_array_equal(state.cost_counts.tests, counts.tests)
    cost = state.cost
    assert cost["counter"] == counter.lower() and cost["range"] == list(counts.cost_range)
    assert cost["mean"] == counts.statistics[counter.lower()]["mean"]
    assert cost["sah_predicted"] == state.stats["sah_cost"]
    assert cost["sah_measured"] == counts.statistics["sah"]["mean_entered"]
    assert (counts.nodes > 0).mean() > 0.3  # the camera sees the scene


def test_the_panel_shows_the_legend_and_the_numbers(addon, render_scene):  # noqa: F811
    settings = bpy.context.scene.kdcast
    settings.shading = "COST"
    log = draw_cost_panel(addon)
    props = {entry["name"] for entry in log if entry["kind"] == "prop"}
    assert {"cost_counter", "cost_range_mode"} <= props
    assert any(entry["kind"] == "label" and entry["text"].startswith("Render the preview")
               for entry in log)
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    cost = addon.session.state().cost
    number = addon.cost_view.number
    log = draw_cost_panel(addon)
    buttons = [entry for entry in log if entry["kind"] == "operator"]
    explained = {entry["properties"].topic: entry["text"] for entry in buttons}
    assert set(explained) == {"legend", "mean", "p99", "predicted", "measured"}
    legend = [entry["text"] for entry in buttons if entry["properties"].topic == "legend"]
    assert legend == [number(cost["range"][0]), number(cost["range"][1])]  # the legend's two ends
    assert explained["mean"] == "Mean {}".format(number(cost["mean"]))
    assert explained["p99"] == "99th pct {}".format(number(cost["p99"]))
    assert explained["predicted"] == "Predicted {}".format(number(cost["sah_predicted"]))
    assert explained["measured"] == "Measured {}".format(number(cost["sah_measured"]))
    # Each number says what it means when hovered.
    explain = bpy.types.KDCAST_OT_explain_cost
    for topic in explained:
        properties = type("Properties", (), {"topic": topic})()
        assert explain.description(bpy.context, properties) == addon.cost_view.EXPLANATIONS[topic]
    assert bpy.ops.kdcast.explain_cost(topic="predicted") == {"FINISHED"}


def test_the_numbers_grey_out_once_the_scene_changes(addon, render_scene):  # noqa: F811
    # Like the preview's own numbers: after a change they describe the scene as it was.
    import scenes
    bpy.context.scene.kdcast.shading = "COST"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}

    def numbers(log):
        return [entry for entry in log if entry["kind"] == "operator"]
    assert all(entry["active"] for entry in numbers(draw_cost_panel(addon)))
    render_scene["box"].location.x += 0.5
    scenes.update()
    assert addon.session.state().out_of_date
    log = draw_cost_panel(addon)
    assert numbers(log) and not any(entry["active"] for entry in numbers(log))
    assert all(entry["active"] for entry in log if entry["name"] == "cost_counter")  # still live


def test_the_cost_panel_shows_only_for_the_cost_shading(addon, render_scene):  # noqa: F811
    settings = bpy.context.scene.kdcast
    settings.shading = "SIMPLE"
    assert not addon.ui.KDCAST_PT_cost_view.poll(bpy.context)
    settings.shading = "COST"
    assert addon.ui.KDCAST_PT_cost_view.poll(bpy.context)


def test_the_report_carries_the_cost_view(addon, render_scene):  # noqa: F811
    settings = bpy.context.scene.kdcast
    settings.shading, settings.cost_counter = "COST", "TESTS"
    settings.cost_range_top = 4.0  # a fixed range
    assert settings.cost_range_mode == "FIXED"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    report = addon.report.build_report(bpy.context)
    assert report["shading"] == "cost"
    assert report["cost_view"]["range"] == [0.0, 4.0] and report["cost_view"]["range_given"]
    assert "## Cost view" in addon.report.to_markdown(report)
    # Another shading leaves no stale cost numbers behind.
    settings.shading = "SIMPLE"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    assert addon.report.build_report(bpy.context)["cost_view"] is None
