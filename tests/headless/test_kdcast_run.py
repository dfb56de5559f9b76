"""blender_scripts/kdcast_run.py end to end: `blender -b ... -P kdcast_run.py -- ...` on small scenes."""

import json
import os

import numpy as np
import pytest

from conftest import REPO, describe

RUN = "blender_scripts/kdcast_run.py"
REQUIRED_KEYS = ("blender_version", "triangles", "nodes", "leaves", "min_depth", "max_depth",
                 "build_seconds", "pixels", "fps_kdtree", "fps_brute", "shading", "threads",
                 "sweep_steps")
SWEEP_STEPS = ("gather", "sort", "group", "sweep", "terminate", "split_plane")
BACKGROUND = 64  # the renderer's 0.25 grey, written without a transfer curve


def read_png(path):
    image_module = pytest.importorskip("PIL.Image")
    with image_module.open(path) as image:
        return np.asarray(image.convert("RGB"))


def read_report(out):
    with open(os.path.join(out, "report.json"), encoding="utf-8") as handle:
        return json.load(handle)


@pytest.fixture(scope="module")
def shadows_run(run_blender, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("shadows"))
    completed = run_blender(RUN, "--goal", 100, "--out", out, "--shading", "shadows",
                            "--width", 64, "--height", 48, "--boxes")
    assert completed.returncode == 0, describe(completed)
    return out, completed


def test_writes_the_four_files(shadows_run):
    out, completed = shadows_run
    for name in ("preview.png", "report.json", "report.md", "scene.blend"):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    assert os.path.join(out, "preview.png") in completed.stdout  # says where the results are


def test_report_has_the_required_keys_and_sane_values(shadows_run):
    report = read_report(shadows_run[0])
    missing = [key for key in REQUIRED_KEYS if key not in report]
    assert not missing
    assert 120 <= report["triangles"] <= 150  # GOAL=100 is about 134 triangles
    assert report["nodes"] == 2 * report["leaves"] - 1  # a binary tree
    assert 0 <= report["min_depth"] <= report["max_depth"]
    assert report["build_seconds"] > 0
    assert report["pixels"] == 64 * 48
    assert report["fps_kdtree"] > 0
    assert report["fps_brute"] > 0  # 134 triangles: the linear list is fast enough to measure
    assert report["brute_status"].startswith("measured")
    assert report["shading"] == "shadows"
    assert report["threads"] >= 1
    assert report["source"] == "built-in GOAL scene" and report["goal"] == 100


def test_sweep_steps_point_into_the_source(shadows_run):
    steps = read_report(shadows_run[0])["sweep_steps"]
    for name in SWEEP_STEPS:
        where = steps[name]
        path = os.path.join(REPO, where["file"])
        with open(path, encoding="utf-8") as handle:
            lines = handle.read().count("\n") + 1
        assert 1 <= where["first_line"] <= where["last_line"] <= lines, name


def test_markdown_report_names_the_numbers(shadows_run):
    out = shadows_run[0]
    report = read_report(out)
    with open(os.path.join(out, "report.md"), encoding="utf-8") as handle:
        markdown = handle.read()
    assert str(report["triangles"]) in markdown
    assert "Without the kd-tree: measured" in markdown


def test_preview_png_is_the_render(shadows_run):
    pixels = read_png(os.path.join(shadows_run[0], "preview.png"))
    assert pixels.shape == (48, 64, 3)
    assert (pixels[0, 0] == BACKGROUND).all()          # the camera sees sky in its top-left corner
    objects = (pixels != BACKGROUND).any(axis=2)
    assert objects.mean() > 0.3                         # the floor and objects fill the frame
    assert len({tuple(p) for p in pixels[objects]}) > 10  # shaded, coloured, not one flat colour


def test_scene_blend_has_the_boxes(shadows_run, run_blender, tmp_path):
    checker = tmp_path / "check_boxes.py"
    checker.write_text(
        "import bpy, sys\n"
        "boxes = bpy.data.collections.get('kdcast Boxes')\n"
        "sys.exit(0 if boxes is not None and len(boxes.all_objects) > 0 else 3)\n")
    completed = run_blender(str(checker), blend=os.path.join(shadows_run[0], "scene.blend"))
    assert completed.returncode == 0, describe(completed)


def test_a_given_blend_is_used(shadows_run, run_blender, tmp_path):
    blend = os.path.join(shadows_run[0], "scene.blend")
    out = str(tmp_path / "from_blend")
    completed = run_blender(RUN, "--out", out, "--width", 32, "--height", 24, "--no-brute",
                            blend=blend)
    assert completed.returncode == 0, describe(completed)
    report = read_report(out)
    assert report["source"] == blend
    # The saved boxes are kdcast's own objects: the export leaves them out.
    assert report["triangles"] == read_report(shadows_run[0])["triangles"]


def test_brdf_smooth_single_thread(run_blender, tmp_path):
    out = str(tmp_path)
    completed = run_blender(RUN, "--goal", 100, "--out", out, "--shading", "brdf", "--smooth",
                            "--threads", 1, "--width", 32, "--height", 24, "--no-brute")
    assert completed.returncode == 0, describe(completed)
    report = read_report(out)
    assert report["shading"] == "brdf" and report["smooth_normals"] is True
    assert report["threads"] == 1
    assert read_png(os.path.join(out, "preview.png")).shape == (24, 32, 3)


def test_no_brute_and_region(run_blender, tmp_path):
    out = str(tmp_path)
    completed = run_blender(RUN, "--goal", 100, "--out", out, "--width", 64, "--height", 48,
                            "--region-size", 16, "--no-brute")
    assert completed.returncode == 0, describe(completed)
    report = read_report(out)
    assert report["fps_brute"] is None
    assert "--no-brute" in report["brute_status"]
    assert report["pixels"] == 16 * 16
    pixels = read_png(os.path.join(out, "preview.png"))
    inside = np.zeros((48, 64), dtype=bool)
    inside[16:32, 24:40] = True                        # the centred 16 x 16 square
    assert (pixels[~inside] == BACKGROUND).all()
    assert (pixels[inside] != BACKGROUND).any()


def test_too_slow_brute_force_is_skipped_with_the_reason(run_blender, tmp_path):
    out = str(tmp_path)
    completed = run_blender(RUN, "--goal", 100, "--out", out, "--width", 32, "--height", 24,
                            "--brute-limit", 0)
    assert completed.returncode == 0, describe(completed)
    report = read_report(out)
    assert report["fps_brute"] is None
    assert report["brute_status"].startswith("skipped")
    assert "extrapolated" in report["brute_status"]
    assert report["brute_estimated_seconds"] > 0


def test_stale_outputs_are_removed(run_blender, tmp_path):
    stale = tmp_path / "scene.blend"
    stale.write_bytes(b"from an earlier run")
    completed = run_blender(RUN, "--goal", 100, "--out", str(tmp_path), "--width", 16,
                            "--height", 12, "--no-brute")
    assert completed.returncode == 0, describe(completed)
    assert not stale.exists()


def test_unreadable_blend_fails(run_blender, tmp_path):
    bad = tmp_path / "broken.blend"
    bad.write_bytes(b"this is not a blend file")
    out = tmp_path / "out"
    completed = run_blender(RUN, "--out", str(out), blend=str(bad))
    assert completed.returncode != 0, describe(completed)
    assert not (out / "report.json").exists()


def test_operator_errors_fail_clearly(run_blender, tmp_path):
    maker = tmp_path / "make_blend.py"
    blend = tmp_path / "no_camera.blend"
    maker.write_text(
        "import bpy\n"
        "bpy.data.objects.remove(bpy.data.objects['Camera'])\n"
        "bpy.ops.wm.save_as_mainfile(filepath={!r})\n".format(str(blend)))
    made = run_blender(str(maker))
    assert made.returncode == 0 and blend.exists(), describe(made)
    completed = run_blender(RUN, "--out", str(tmp_path / "out"), blend=str(blend))
    assert completed.returncode == 1, describe(completed)
    error = [line for line in completed.stderr.splitlines() if line.startswith("kdcast_run: error:")]
    assert len(error) == 1, describe(completed)
    # The add-on's own words, passed on: which operator failed and that the camera is missing.
    assert "kdcast.render_preview failed:" in error[0] and "camera" in error[0].lower()


def test_blend_and_goal_together_fail_clearly(shadows_run, run_blender, tmp_path):
    completed = run_blender(RUN, "--goal", 100, "--out", str(tmp_path),
                            blend=os.path.join(shadows_run[0], "scene.blend"))
    assert completed.returncode == 1, describe(completed)
    assert "kdcast_run: error: give either a .blend file or --goal" in completed.stderr


@pytest.fixture(scope="module")
def cost_run(run_blender, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("cost"))
    completed = run_blender(RUN, "--goal", 300, "--out", out, "--shading", "cost", "--cost", "tests",
                            "--width", 64, "--height", 48, "--no-brute")
    assert completed.returncode == 0, describe(completed)
    return out, completed


def test_the_cost_view_writes_its_image_legend_counts_and_numbers(cost_run):
    import kdcast
    out, completed = cost_run
    for name in ("cost.png", "cost_legend.png", "cost_counts.npz", "preview.png"):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    report = read_report(out)
    cost = report["cost_view"]
    assert report["shading"] == "cost" and cost["counter"] == "tests"
    counts = np.load(os.path.join(out, "cost_counts.npz"))
    tests = counts["tests"].astype(np.float64)
    assert tests.shape == (48, 64) and counts["nodes"].dtype == np.uint32
    # The report's numbers are the counts' own.
    assert cost["range"] == [0.0, np.percentile(tests, 99)] and not cost["range_given"]
    assert cost["mean"] == pytest.approx(tests.mean()) and cost["max"] == tests.max()
    assert cost["p99"] == np.percentile(tests, 99)
    assert cost["pixels"] == 64 * 48 and 0 < cost["entered"] <= cost["pixels"]
    entered = (counts["nodes"].astype(np.int64) + counts["leaves"]) > 0
    assert cost["entered"] == entered.sum()
    sah = cost["traversal_cost"] * counts["nodes"].astype(np.float64) + cost["intersection_cost"] * tests
    assert cost["sah_measured"] == pytest.approx(sah[entered].mean())
    assert cost["sah_predicted"] == report["sah_cost"]
    # cost.png is the cost view: each pixel the colour map's entry for its count, row 0 on top.
    table = kdcast.cost_colour_map()
    index = np.clip(np.floor(256 * tests / cost["range"][1]), 0, 255).astype(int)
    want = np.rint(np.clip(table[index], 0, 1) * 255)[::-1]
    np.testing.assert_array_equal(read_png(os.path.join(out, "cost.png")), want)
    np.testing.assert_array_equal(read_png(os.path.join(out, "preview.png")), want)
    legend = read_png(os.path.join(out, "cost_legend.png"))
    assert legend.shape[1] == 512 and (legend == 0).all(axis=2).any()  # the numbers' ink
    with open(os.path.join(out, "report.md"), encoding="utf-8") as handle:
        markdown = handle.read()
    assert "## Cost view" in markdown and "cost_legend.png" in markdown
    assert "cost view: tests per pixel" in completed.stdout


@pytest.mark.parametrize("counter", ["nodes", "tests"])
def test_the_cost_view_panel_and_kdcast_run_give_the_same_numbers(run_blender, tmp_path, counter):
    # The "Done when": the GOAL scene's Cost View panel (reached as a user does, in
    # cost_panel_in_blender.py) and kdcast_run.py --shading cost on the same scene, camera and size
    # say the same, to the last digit, and the panel's texts are those numbers.
    goal, width, height = 1000, 96, 72
    panel_json = str(tmp_path / "panel.json")
    completed = run_blender("tests/headless/cost_panel_in_blender.py", panel_json, goal, width, height, counter)
    assert completed.returncode == 0, describe(completed)
    with open(panel_json, encoding="utf-8") as handle:
        panel = json.load(handle)
    out = str(tmp_path / "run")
    completed = run_blender(RUN, "--goal", goal, "--out", out, "--shading", "cost", "--cost", counter,
                            "--width", width, "--height", height, "--no-brute")
    assert completed.returncode == 0, describe(completed)
    headless = read_report(out)["cost_view"]
    for key in ("counter", "range", "mean", "p99", "max", "pixels", "entered", "sah_predicted",
                "sah_measured", "traversal_cost", "intersection_cost", "per_pixel"):
        assert panel["cost"][key] == headless[key], key
    counts = np.load(os.path.join(out, "cost_counts.npz"))
    assert panel["nodes_sum"] == counts["nodes"].sum() and panel["tests_sum"] == counts["tests"].sum()
    assert headless["pixels"] == width * height and headless["entered"] > width * height // 4
    assert headless["sah_predicted"] > 0 and headless["sah_measured"] > 0 and headless["range"][1] > 0

    # What the panel shows: the legend's two ends, then mean, 99th percentile, predicted and
    # measured, each the number above to three significant digits.
    buttons = [item["text"] for item in panel["panel"] if item["kind"] == "operator"]
    assert [text.rsplit(" ", 1)[0] for text in buttons[2:]] == ["Mean", "99th pct", "Predicted", "Measured"]
    shown = [float(text.rsplit(" ", 1)[-1]) for text in buttons]
    wanted = headless["range"] + [headless[key] for key in ("mean", "p99", "sah_predicted", "sah_measured")]
    np.testing.assert_allclose(shown, wanted, rtol=5e-3, atol=5e-3)
    assert "{} per pixel".format(counter.capitalize() if counter != "tests" else "Triangle Tests") in [
        item["text"] for item in panel["panel"] if item["kind"] == "label"]
    # kdcast_run's summary line prints the legend and the SAH costs as the panel shows them.
    line = next(line for line in completed.stdout.splitlines() if "cost view:" in line)
    assert "legend {} .. {}".format(buttons[0], buttons[1]) in line, line
    assert "predicted {}, measured {}".format(buttons[4].split()[-1], buttons[5].split()[-1]) in line, line


def test_a_fixed_cost_range(run_blender, tmp_path):
    out = str(tmp_path)
    completed = run_blender(RUN, "--goal", 100, "--out", out, "--shading", "cost", "--cost", "sah",
                            "--cost-top", 500, "--width", 32, "--height", 24, "--no-brute")
    assert completed.returncode == 0, describe(completed)
    cost = read_report(out)["cost_view"]
    assert cost["counter"] == "sah" and cost["range"] == [0.0, 500.0] and cost["range_given"]


@pytest.mark.parametrize("arguments, message", [
    (["--goal", 100, "--out", "OUT", "--shading", "cost", "--cost", "foo"], "invalid choice"),
    (["--goal", 100, "--out", "OUT", "--shading", "cost", "--cost-top", 0], "must be a positive number"),
    (["--goal", 100, "--out", "OUT", "--shading", "phong"], "invalid choice"),
    (["--goal", 0, "--out", "OUT"], "must be a positive integer"),
    (["--goal", 100], "--out"),
])
def test_bad_arguments_fail_clearly(run_blender, tmp_path, arguments, message):
    arguments = [str(tmp_path) if a == "OUT" else a for a in arguments]
    completed = run_blender(RUN, *arguments)
    assert completed.returncode != 0, describe(completed)
    assert message in completed.stderr
