"""blender_scripts/kdcast_scaling.py and scripts/plot_scaling.py on the two smallest GOALs."""

import csv
import json
import os
import subprocess
import sys

import pytest

from conftest import REPO, describe

SCALING = "blender_scripts/kdcast_scaling.py"
PLOT = os.path.join(REPO, "scripts", "plot_scaling.py")


def load(out):
    with open(os.path.join(out, "scaling.json"), encoding="utf-8") as handle:
        return json.load(handle)


@pytest.fixture(scope="module")
def small_table(run_blender, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("scaling"))
    completed = run_blender(SCALING, "--out", out, "--max-goal", 1000, "--min-seconds", 0,
                            "--width", 160, "--height", 120, "--region-size", 51)
    assert completed.returncode == 0, describe(completed)
    return out, completed


def test_rows_for_each_goal_up_to_the_maximum(small_table):
    result = load(small_table[0])
    assert [row["goal"] for row in result["rows"]] == [100, 1000]
    small, large = result["rows"]
    assert small["triangles"] < large["triangles"]
    for row in result["rows"]:
        assert row["pixels"] == 51 * 51
        assert row["nodes"] == 2 * row["leaves"] - 1
        assert row["build_seconds"] > 0 and row["fps_kdtree"] > 0
        assert row["kdtree_frames"] >= 3  # a median, not one noisy frame
        # Tiny scenes: the linear list is measured, not extrapolated.
        assert row["brute_status"] == "measured" and row["fps_brute"] > 0
        assert row["fps_brute_extrapolated"] is None
        assert row["speedup"] == pytest.approx(row["fps_kdtree"] / row["fps_brute"])
        # What a camera ray costs (a Cost render of the same view).
        assert row["mean_nodes_per_ray"] > 0 and row["mean_tests_per_ray"] > 0
        assert row["sah_measured"] > 0
    assert small["mean_nodes_per_ray"] < large["mean_nodes_per_ray"]  # a deeper tree for more triangles
    assert result["threads"] >= 1 and result["cpu"]


def test_csv_and_markdown_match_the_json(small_table):
    out = small_table[0]
    rows = load(out)["rows"]
    with open(os.path.join(out, "scaling.csv"), newline="", encoding="utf-8") as handle:
        table = list(csv.DictReader(handle))
    assert [int(r["triangles"]) for r in table] == [r["triangles"] for r in rows]
    with open(os.path.join(out, "scaling.md"), encoding="utf-8") as handle:
        markdown = handle.read()
    assert "| GOAL | triangles | build (s) |" in markdown and "mean nodes / tests per ray |" in markdown
    for row in rows:
        assert "| {} | {} |".format(row["goal"], row["triangles"]) in markdown
    assert "FPS with kd-tree" in small_table[1].stdout  # the printed table


def test_plots_were_drawn_from_the_json(small_table):
    image_module = pytest.importorskip("PIL.Image")
    for name in ("build_time.png", "fps.png"):
        with image_module.open(os.path.join(small_table[0], name)) as image:
            assert image.size[0] > 300 and image.size[1] > 200


def test_slow_brute_force_is_marked_extrapolated(run_blender, tmp_path):
    out = str(tmp_path)
    completed = run_blender(SCALING, "--out", out, "--max-goal", 100, "--min-seconds", 0,
                            "--width", 64, "--height", 48, "--region-size", 21,
                            "--brute-limit", 0, "--no-plot")
    assert completed.returncode == 0, describe(completed)
    (row,) = load(out)["rows"]
    assert row["fps_brute"] is None and row["speedup"] is None
    assert row["fps_brute_extrapolated"] > 0
    assert row["brute_status"].startswith("skipped")
    with open(os.path.join(out, "scaling.md"), encoding="utf-8") as handle:
        assert "extrapolated" in handle.read()


def test_plot_script_rejects_a_json_without_rows(tmp_path):
    pytest.importorskip("matplotlib")
    bad = tmp_path / "scaling.json"
    bad.write_text(json.dumps({"rows": []}))
    completed = subprocess.run([sys.executable, PLOT, str(bad)], capture_output=True, text=True)
    assert completed.returncode == 1
    assert "has no rows" in completed.stderr


def test_plot_script_draws_extrapolated_points(tmp_path):
    pytest.importorskip("matplotlib")
    rows = [{"triangles": n, "build_seconds": n * 1e-6, "fps_kdtree": 100.0,
             "fps_brute": 1e4 / n if n < 5000 else None,
             "fps_brute_extrapolated": None if n < 5000 else 1e4 / n} for n in (134, 1210, 12014)]
    path = tmp_path / "scaling.json"
    path.write_text(json.dumps({"rows": rows, "region_size": 201, "cpu": "test", "threads": 1,
                                "date": "2026-01-01"}))
    completed = subprocess.run([sys.executable, PLOT, str(path)], capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "build_time.png").stat().st_size > 0
    assert (tmp_path / "fps.png").stat().st_size > 0
