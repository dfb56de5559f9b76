"""The course's scaling table: GOAL = 100 ... 1M, build time and FPS with and without the kd-tree.

    blender -b --factory-startup --python-exit-code 1 -P blender_scripts/kdcast_scaling.py \\
        -- --out DIR [--max-goal 1000000] [--threads N] [--brute-limit 3]

For each GOAL scene (blender_scripts/goal_scene.py) it builds the tree through the add-on and renders
the course's view, the centred 201 x 201 pixels of a 640 x 480 frame, with the kd-tree and with the
linear list, and once in the Cost shading, for the mean interior nodes and triangle tests per
camera ray (over every ray of the view, misses of the tree's box counting 0): why the frame time
grows like log N. The linear list is measured only while a frame takes under --brute-limit seconds (a
small probe render predicts it); beyond that the row says "skipped" and shows the probe's
extrapolation, marked as such. Writes DIR/scaling.json, .csv, .md and prints the table; the PNG
plots are drawn from the JSON by scripts/plot_scaling.py with the project's .venv (matplotlib is not
needed inside Blender).
"""

import argparse
import csv
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import traceback

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import goal_scene  # noqa: E402
import headless  # noqa: E402
from headless import HeadlessError  # noqa: E402

GOALS = (100, 1_000, 10_000, 100_000, 1_000_000)
CSV_COLUMNS = ("goal", "triangles", "nodes", "leaves", "min_depth", "max_depth", "build_seconds",
               "memory_bytes", "pixels", "fps_kdtree", "kdtree_frames", "fps_brute",
               "fps_brute_extrapolated", "brute_status", "speedup", "mean_nodes_per_ray",
               "mean_tests_per_ray", "sah_cost", "sah_measured")


def parse_arguments(argv):
    parser = argparse.ArgumentParser(prog="kdcast_scaling.py",
                                     description="The course's GOAL scaling table for kdcast.")
    parser.add_argument("--out", required=True, help="folder for scaling.json/.csv/.md and plots")
    parser.add_argument("--max-goal", type=int, default=1_000_000,
                        help="largest GOAL of 100, 1k, 10k, 100k, 1M to run (default 1M)")
    headless.add_threads_argument(parser)
    parser.add_argument("--brute-limit", type=float, default=3.0,
                        help="measure the linear list only while a frame takes under this many "
                             "seconds (default 3)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--region-size", type=int, default=201, help="centred square (course: 201)")
    parser.add_argument("--min-seconds", type=float, default=0.5,
                        help="render each kd-tree frame repeatedly until this much render time "
                             "has passed (at least 3, at most 30 frames; the median counts)")
    parser.add_argument("--no-plot", action="store_true", help="do not call scripts/plot_scaling.py")
    args = parser.parse_args(argv)
    if args.max_goal < GOALS[0]:
        parser.error("--max-goal must be at least {}".format(GOALS[0]))
    return args


def median_frame_seconds(settings, accelerator, min_seconds, min_frames=3, max_frames=30):
    """Median of repeated renders: single frames of a few ms are too noisy to quote."""
    frames = []
    while len(frames) < min_frames or (sum(frames) < min_seconds and len(frames) < max_frames):
        frames.append(headless.render(settings, accelerator))
    return statistics.median(frames), len(frames)


def measure_goal(goal, args, settings):
    scene_info = goal_scene.build_goal_scene(goal)
    headless.run_operator("build_tree")
    stats = dict(headless.session_state().stats)
    row = {"goal": goal, "objects": scene_info["objects"]}
    for key in ("triangles", "nodes", "leaves", "min_depth", "max_depth", "build_seconds",
                "memory_bytes", "sah_cost"):
        row[key] = stats.get(key)
    row["pixels"] = headless.traced_pixels(settings)

    seconds, frames = median_frame_seconds(settings, "KDTREE", args.min_seconds)
    row.update(fps_kdtree=1.0 / seconds, kdtree_frames=frames)

    estimate, probe_pixels, probe_seconds = headless.estimate_brute_seconds(settings)
    row.update(brute_probe_pixels=probe_pixels, brute_probe_seconds=probe_seconds,
               brute_estimated_seconds=estimate)
    if estimate <= args.brute_limit:
        # Slow frames are steady enough to time once; fast ones get the same repeats as the tree.
        seconds, frames = median_frame_seconds(settings, "BRUTE", args.min_seconds,
                                               min_frames=1 if estimate > 0.3 else 3)
        row.update(fps_brute=1.0 / seconds, brute_frames=frames, fps_brute_extrapolated=None,
                   brute_status="measured")
        row["speedup"] = row["fps_kdtree"] / row["fps_brute"]
    else:
        row.update(fps_brute=None, brute_frames=0, fps_brute_extrapolated=1.0 / estimate,
                   brute_status="skipped: ~{:.3g} s per frame predicted by a {}-pixel probe "
                                "(limit {:g} s)".format(estimate, probe_pixels, args.brute_limit))
        row["speedup"] = None
    row.update(measure_cost(settings))
    return row


def measure_cost(settings):
    """What the view's camera rays cost in the tree: one render in the Cost shading (its time
    is not a frame of the table)."""
    shading = settings.shading
    settings.shading = "COST"
    try:
        headless.render(settings, "KDTREE")
    finally:
        settings.shading = shading
    cost = headless.session_state().cost
    per_pixel = cost["per_pixel"]
    return {"mean_nodes_per_ray": per_pixel["nodes"]["mean"],
            "mean_leaves_per_ray": per_pixel["leaves"]["mean"],
            "mean_tests_per_ray": per_pixel["tests"]["mean"], "sah_measured": cost["sah_measured"]}


def cpu_model():
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def format_fps(value):
    return "{:.3g}".format(value) if value is not None else "—"


def brute_cell(row):
    if row["fps_brute"] is not None:
        return format_fps(row["fps_brute"])
    return "skipped (~{} extrapolated)".format(format_fps(row["fps_brute_extrapolated"]))


def speedup_cell(row):
    if row["speedup"] is not None:
        return "{:.0f}×".format(row["speedup"])
    return "~{:.0f}× (extrapolated)".format(row["fps_kdtree"] / row["fps_brute_extrapolated"])


TABLE_HEADER = ("GOAL", "triangles", "build (s)", "nodes", "leaves", "depth min–max",
                "FPS without kd-tree", "FPS with kd-tree", "speed-up", "mean nodes / tests per ray")


def cost_cell(row):
    if row.get("mean_nodes_per_ray") is None:
        return "—"
    return "{:.1f} / {:.1f}".format(row["mean_nodes_per_ray"], row["mean_tests_per_ray"])


def table_rows(rows):
    return [(str(r["goal"]), str(r["triangles"]), "{:.4f}".format(r["build_seconds"]),
             str(r["nodes"]), str(r["leaves"]), "{}–{}".format(r["min_depth"], r["max_depth"]),
             brute_cell(r), format_fps(r["fps_kdtree"]), speedup_cell(r), cost_cell(r)) for r in rows]


def markdown_table(rows):
    lines = ["| " + " | ".join(TABLE_HEADER) + " |", "|" + "---|" * len(TABLE_HEADER)]
    lines += ["| " + " | ".join(cells) + " |" for cells in table_rows(rows)]
    return "\n".join(lines)


def text_table(rows):
    cells = [TABLE_HEADER] + table_rows(rows)
    widths = [max(len(row[i]) for row in cells) for i in range(len(TABLE_HEADER))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells)


def write_outputs(out, result):
    paths = {name: os.path.join(out, "scaling." + name) for name in ("json", "csv", "md")}
    with open(paths["json"], "w", encoding="utf-8") as handle:
        json.dump(result, handle, indent=2)
        handle.write("\n")
    with open(paths["csv"], "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(result["rows"])
    with open(paths["md"], "w", encoding="utf-8") as handle:
        handle.write("# kdcast scaling (the course's GOAL table)\n\n{}\n\n{}\n".format(
            describe(result), markdown_table(result["rows"])))
    return paths


def describe(result):
    return ("{date}, {cpu}, {threads} thread(s), Blender {blender}; {width} × {height} frame, "
            "centred {region} × {region} region ({pixels} pixels), simple shading. FPS without the "
            "kd-tree is measured while a frame takes under {limit:g} s, otherwise extrapolated from "
            "a small probe render and marked so. Mean nodes / tests per ray: interior nodes and "
            "ray-triangle tests of a camera ray, over every ray of the view (a Cost render). Load "
            "average {load[0]:.2f} before, {load[1]:.2f} after.".format(
                date=result["date"], cpu=result["cpu"], threads=result["threads"],
                blender=result["blender_version"], width=result["width"], height=result["height"],
                region=result["region_size"], pixels=result["rows"][0]["pixels"],
                limit=result["brute_limit_seconds"], load=result["load_average"]))


def plot(json_path, out):
    """Draw the PNGs with the project's .venv (matplotlib lives there, not in Blender)."""
    python = os.path.join(headless.REPO, ".venv", "bin", "python")
    command = [python, os.path.join(headless.REPO, "scripts", "plot_scaling.py"), json_path,
               "--out", out]
    if not os.path.isfile(python):
        print("kdcast_scaling: no .venv: draw the plots later with: " + " ".join(command))
        return False
    completed = subprocess.run(command)
    if completed.returncode != 0:
        raise HeadlessError("scripts/plot_scaling.py failed (status {})".format(completed.returncode))
    return True


def run(args):
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    headless.load_addon()
    headless.require_native()
    scene = bpy.context.scene
    goals = [goal for goal in GOALS if goal <= args.max_goal]
    # Other work on the machine slows every number down: record how busy it was.
    load_before = os.getloadavg()[0]
    rows = []
    for goal in goals:
        started = time.perf_counter()
        # Settings live on the scene; set them again after build_goal_scene replaced its content.
        settings = headless.configure(scene, width=args.width, height=args.height,
                                      region_size=args.region_size, threads=args.threads)
        row = measure_goal(goal, args, settings)
        rows.append(row)
        print("kdcast_scaling: GOAL {:>7}: {:>8} triangles, build {:.4f} s, {} FPS with the kd-tree, "
              "without: {} ({:.1f} s)".format(goal, row["triangles"], row["build_seconds"],
                                             format_fps(row["fps_kdtree"]), brute_cell(row),
                                             time.perf_counter() - started), flush=True)
    result = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "threads": headless.thread_total(scene.kdcast),
        "blender_version": bpy.app.version_string,
        "width": args.width, "height": args.height, "region_size": args.region_size,
        "shading": "simple",
        "brute_limit_seconds": args.brute_limit,
        "load_average": [load_before, os.getloadavg()[0]],
        "rows": rows,
    }
    paths = write_outputs(out, result)
    print()
    print(describe(result))
    print(text_table(rows))
    print()
    for name, path in paths.items():
        print("kdcast_scaling: {:4} {}".format(name, path))
    if not args.no_plot and plot(paths["json"], out):
        print("kdcast_scaling: plots in {}".format(out))


def main():
    try:
        run(parse_arguments(headless.script_arguments()))
    except HeadlessError as exc:
        print("kdcast_scaling: error: {}".format(exc), file=sys.stderr)
        sys.exit(1)
    except SystemExit:
        raise
    except BaseException:
        traceback.print_exc()
        print("kdcast_scaling: error: unexpected failure (traceback above)", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
