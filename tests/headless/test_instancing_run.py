"""kdcast_run.py on a geometry-nodes scatter (blender_scripts/scatter_scene.py): the two-level
tree by default, the flattened one with --instancing off, the same picture and the same counts."""

import json
import os

import numpy as np
import pytest

from conftest import describe

RUN = "blender_scripts/kdcast_run.py"
SCATTER = "blender_scripts/scatter_scene.py"
COUNT = 30
ICO_TRIANGLES = 320  # an ico sphere of 3 subdivisions


def read_png(path):
    image_module = pytest.importorskip("PIL.Image")
    with image_module.open(path) as image:
        return np.asarray(image.convert("RGB")).astype(int)


def read_report(out):
    with open(os.path.join(out, "report.json"), encoding="utf-8") as handle:
        return json.load(handle)


@pytest.fixture(scope="module")
def scatter(run_blender, tmp_path_factory):
    blend = str(tmp_path_factory.mktemp("scatter") / "scatter.blend")
    completed = run_blender(SCATTER, "--out", blend, "--count", COUNT, "--mesh", "ico")
    assert completed.returncode == 0, describe(completed)
    return blend


@pytest.fixture(scope="module")
def runs(run_blender, scatter, tmp_path_factory):
    outs = {}
    for instancing in ("auto", "off"):
        out = str(tmp_path_factory.mktemp(instancing))
        completed = run_blender(RUN, "--out", out, "--width", 80, "--height", 60, "--shading",
                                "shadows", "--instancing", instancing, blend=scatter)
        assert completed.returncode == 0, describe(completed)
        outs[instancing] = (out, completed)
    return outs


def test_auto_builds_the_two_level_tree_and_reports_it(runs):
    out, completed = runs["auto"]
    report = read_report(out)
    assert report["instancing"] == "two-level" and report["instancing_setting"] == "auto"
    assert report["instances"] == COUNT + 1 and report["meshes"] == 2  # the ico spheres, the floor
    assert report["unique_triangles"] == ICO_TRIANGLES + 2
    assert report["shown_triangles"] == report["triangles"] == COUNT * ICO_TRIANGLES + 2
    assert report["memory_bytes"] > 0 and report["build_seconds"] > 0
    assert report["render_route"] == "two-level kd-tree"
    assert "two-level tree: {} instances of 2 meshes".format(COUNT + 1) in completed.stdout
    markdown = open(os.path.join(out, "report.md"), encoding="utf-8").read()
    assert "| shown triangles | {} |".format(COUNT * ICO_TRIANGLES + 2) in markdown


def test_off_flattens_and_shows_the_same_picture(runs):
    auto, off = read_report(runs["auto"][0]), read_report(runs["off"][0])
    assert off["instancing"] == "flattened" and off["instances"] is None
    assert off["triangles"] == auto["shown_triangles"]
    a = read_png(os.path.join(runs["auto"][0], "preview.png"))
    b = read_png(os.path.join(runs["off"][0], "preview.png"))
    differs = np.abs(a - b).max(axis=2) > 1
    assert differs.mean() <= 0.005, differs.sum()
    assert np.mean(np.abs(b - 64).max(axis=2) > 2) > 0.3  # the scene is in view


def test_the_linear_list_traces_the_flattened_scatter(runs):
    report = read_report(runs["auto"][0])
    assert report["brute_status"].startswith("measured") and report["fps_brute"] > 0
