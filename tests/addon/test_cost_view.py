"""The preview's Cost shading without Blender: the RenderJob's cost render and counts, the summary
the panel and the report show, the legend image and its numbers."""

import os
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from kdcast_addon import cost_view, render_job
from kdcast_addon.camera import View
from kdcast_addon.scene_arrays import SceneArrays

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "native"))
import geometry  # noqa: E402
from test_render import camera  # noqa: E402


def settings(**changes):
    values = dict(resolution_x=48, resolution_y=36, resolution_scale=1.0, region_size=0,
                  accelerator="KDTREE", shading="COST", smooth_normals=False, threads_mode="AUTO",
                  threads=1, intersector="WATERTIGHT", shadow_offset="SCALED", cost_counter="NODES",
                  cost_range_mode="AUTO", cost_range_top=100.0)
    values.update(changes)
    return SimpleNamespace(**values)


@pytest.fixture(scope="module")
def goal(kdcast):
    vertices, triangles = geometry.goal_scene(2000)
    n = len(triangles)
    arrays = SceneArrays(vertices, triangles, np.zeros(n, np.int32), np.zeros(n, np.int32),
                         np.zeros(n, np.int32), np.full((1, 3), 0.8, np.float32),
                         np.full((1, 3), 0.04, np.float32), np.full(1, 32.0, np.float32), None,
                         lights=np.array([[3.0, -6.0, 9.0]], np.float32))
    return arrays, kdcast.KdTree(vertices, triangles)


def job_for(kdcast, goal, s):
    arrays, tree = goal
    frame = render_job.frame_of(kdcast, s)
    view_inverse, projection_inverse = camera((0.0, -9.0, 4.0), (0.0, 0.0, 0.8), frame.render_width,
                                              frame.render_height)
    view = View(view_inverse, projection_inverse, "test camera")
    return render_job.prepare(kdcast, s, frame, view, SimpleNamespace(arrays=arrays), tree)


@pytest.mark.parametrize("counter", ["NODES", "LEAVES", "TESTS", "SAH"])
def test_a_cost_job_renders_the_cost_view_and_keeps_its_counts(kdcast, goal, counter):
    job = job_for(kdcast, goal, settings(cost_counter=counter, resolution_scale=0.5))
    image, _ = job.render()
    frame = job.frame
    direct, _, counts = kdcast.render(job.scene, job.accelerator, job.view.view_inverse,
                                      job.view.projection_inverse, frame.render_width,
                                      frame.render_height, job.light, shading="cost",
                                      cost=counter.lower(), return_counts=True)
    np.testing.assert_array_equal(image, kdcast.upscale(direct, 48, 36))
    np.testing.assert_array_equal(job.counts.nodes, counts.nodes)
    np.testing.assert_array_equal(job.counts.tests, counts.tests)
    assert job.counts.nodes.shape == (frame.render_height, frame.render_width)  # before the upscale
    assert job.counts.cost == counter.lower()


def test_other_shadings_keep_no_counts(kdcast, goal):
    job = job_for(kdcast, goal, settings(shading="SIMPLE"))
    job.render()
    assert job.counts is None and not job.is_cost


def test_a_fixed_range_is_passed_on(kdcast, goal):
    s = settings(cost_range_mode="FIXED", cost_range_top=7.5, cost_counter="TESTS")
    assert cost_view.cost_range(s) == (0.0, 7.5)
    assert cost_view.cost_range(settings()) is None
    job = job_for(kdcast, goal, s)
    job.render()
    assert job.counts.cost_range == (0.0, 7.5)


def test_record_keeps_the_summary_the_panel_shows(kdcast, goal):
    job = job_for(kdcast, goal, settings(cost_counter="TESTS"))
    job.render()
    tree = goal[1]
    state = SimpleNamespace(stats=tree.stats)
    render_job.record(state, job, 0.01)
    cost = state.cost
    assert state.cost_counts is job.counts
    statistics = job.counts.statistics
    assert cost["counter"] == "tests" and cost["unit"] == "tests"
    assert cost["range"] == list(job.counts.cost_range) and not cost["range_given"]
    assert (cost["mean"], cost["p99"], cost["max"]) == (statistics["tests"]["mean"], statistics["tests"]["p99"],
                                                         statistics["tests"]["max"])
    assert cost["sah_predicted"] == tree.stats["sah_cost"]
    assert cost["sah_measured"] == statistics["sah"]["mean_entered"]
    assert 0 < cost["entered"] < cost["pixels"] == 48 * 36
    # The measured cost is K_T * nodes + K_I * tests over the rays that entered the tree.
    counts = job.counts
    entered = (counts.nodes + counts.leaves) > 0
    sah = tree.stats["traversal_cost"] * counts.nodes.astype(float) + tree.stats["intersection_cost"] * counts.tests
    assert cost["sah_measured"] == pytest.approx(sah[entered].mean(), rel=1e-12)
    # The prediction in the measured number's units: the tree's expected nodes and tests per ray.
    kt, ki = tree.stats["traversal_cost"], tree.stats["intersection_cost"]
    per_ray = cost["predicted_per_ray"]
    assert (per_ray["nodes"], per_ray["tests"]) == (tree.stats["expected_nodes"], tree.stats["expected_tests"])
    assert per_ray["sah"] == pytest.approx(kt * per_ray["nodes"] + ki * per_ray["tests"], rel=1e-12)
    # The default blocks of 4 charge a leaf test per block: the builder's number is the lower one.
    assert cost["sah_predicted"] < per_ray["sah"]
    # The linear list has no predicted cost; another shading clears the numbers.
    brute = cost_view.summary(job.counts, tree.stats, "BRUTE")
    assert brute["sah_predicted"] is None and brute["predicted_per_ray"] is None
    plain = job_for(kdcast, goal, settings(shading="SIMPLE"))
    plain.render()
    render_job.record(state, plain, 0.01)
    assert state.cost is None and state.cost_counts is None


def test_the_report_section_names_every_number(kdcast, goal):
    job = job_for(kdcast, goal, settings(cost_counter="SAH"))
    job.render()
    cost = cost_view.summary(job.counts, goal[1].stats)
    text = "\n".join(cost_view.markdown(cost))
    assert "## Cost view" in text and "shadow rays are not counted" in text
    assert "{:.4g}".format(cost["sah_predicted"]) in text and "{:.4g}".format(cost["sah_measured"]) in text
    per_ray = cost["predicted_per_ray"]
    assert "per triangle test, in the measured number's units: {:.4g}.".format(per_ray["sah"]) in text
    assert "| nodes | " in text and " | {:.4g} |".format(per_ray["nodes"]) in text
    assert " | {:.4g} |".format(per_ray["tests"]) in text
    for name in ("nodes", "leaves", "tests", "SAH cost"):
        assert "| {} |".format(name) in text
    assert cost_view.number(cost["range"][1]) in text


def test_numbers_read_as_people_write_them():
    assert cost_view.number(0.0) == "0" and cost_view.number(37.0) == "37"
    assert cost_view.number(16.29) == "16.3" and cost_view.number(0.125) == "0.125"
    assert cost_view.number(1234.25) == "1234" and cost_view.number(250.0) == "250"
    assert cost_view.number(None) == "—"


def test_the_legend_is_the_colour_map_with_its_ends_numbered(kdcast):
    table = kdcast.cost_colour_map()
    image = cost_view.legend_rgb(table, 0.0, 37.0, width=300)
    assert image.shape[1] == 300 and image.dtype == np.float32
    margin = 12
    bar = image[margin + 5]
    np.testing.assert_array_equal(bar[margin], table[0])
    np.testing.assert_array_equal(bar[300 - margin - 1], table[-1])
    # Dark ink under the left end ("0") and under the right end ("37"), none in between.
    text = image[margin + 32 + margin:]
    ink = np.all(text == 0.0, axis=-1)
    columns = np.nonzero(ink.any(axis=0))[0]
    assert columns.min() < 40 and columns.max() > 260
    assert not ink[:, 60:240].any()
    assert ink[:, :40].sum() != ink[:, 260:].sum()  # "0" and "37" are different glyphs
    # The panel's icons put together are the same ramp.
    segments = cost_view.legend_segments(table, 8, size=16)
    ramp = np.concatenate([s[0, :, :3] for s in segments])
    np.testing.assert_array_equal(ramp, cost_view.legend_colours(table, 8 * 16))
    np.testing.assert_array_equal(ramp[0], table[0])
    np.testing.assert_array_equal(ramp[-1], table[-1])
