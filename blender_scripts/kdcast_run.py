"""kdcast headless run: build the tree, render the preview (with and without it), write a report.

    blender -b [scene.blend] --factory-startup --python-exit-code 1 -P blender_scripts/kdcast_run.py \\
        -- --out DIR [--goal N] [--shading simple|shadows|brdf|cost] [--cost nodes|leaves|tests|sah] \\
           [--cost-top X] [--smooth] [--width W --height H] [--region-size 201] [--threads N] \\
           [--no-brute] [--boxes] [--max-memory-gb GB] [--instancing auto|off]

Without a .blend the built-in GOAL scene is used (--goal, default 10000). Writes DIR/preview.png,
DIR/report.json, DIR/report.md and, with --boxes, DIR/scene.blend (the scene with the tree's boxes
and the "kdcast Report" text). --shading cost renders the cost view (each pixel coloured by its
camera ray's nodes, leaves, triangle tests or SAH cost, --cost) and also writes DIR/cost.png,
DIR/cost_legend.png (the colour bar and the counts at its ends) and DIR/cost_counts.npz (the raw
per-pixel counts); its per-pixel statistics and the SAH cost predicted and measured go to the
report ("cost_view"). Any failure prints "kdcast_run: error: ..." and exits with status 1; so does
a scene whose build is estimated to need more memory than is free (or than --max-memory-gb),
before anything is exported or built. --instancing auto (the default) stores each repeated mesh
once in a two-level tree whenever some geometry repeats (the report gives instances, meshes,
unique and shown triangles); off copies every instance's triangles into one tree.
"""

import argparse
import json
import os
import sys
import time
import traceback

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import goal_scene  # noqa: E402
import headless  # noqa: E402
from headless import HeadlessError  # noqa: E402

DEFAULT_GOAL = 10000
OUTPUT_FILES = ("preview.png", "report.json", "report.md", "scene.blend", "cost.png", "cost_legend.png",
                "cost_counts.npz")


positive_int, non_negative_int = headless.positive_int, headless.non_negative_int


def positive_float(text):
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError("must be a positive number, got {}".format(text))
    return value


def parse_arguments(argv):
    parser = argparse.ArgumentParser(
        prog="kdcast_run.py", description="Build the kd-tree, render the preview and write a report.",
        epilog="Run it as: blender -b [scene.blend] --factory-startup --python-exit-code 1 "
               "-P blender_scripts/kdcast_run.py -- --out DIR [options]")
    parser.add_argument("--out", required=True, help="folder for preview.png, report.json, report.md")
    parser.add_argument("--goal", type=positive_int,
                        help="use the built-in scene of about 1.2*GOAL triangles "
                             "(default {} when no .blend is given)".format(DEFAULT_GOAL))
    parser.add_argument("--shading", choices=sorted(headless.shading_names()), default="simple")
    parser.add_argument("--cost", choices=headless.cost_names(), default="nodes",
                        help="--shading cost: what each pixel shows (default nodes)")
    parser.add_argument("--cost-top", type=positive_float, default=None,
                        help="--shading cost: the count of the brightest colour (default: the 99th "
                             "percentile of the pixels)")
    parser.add_argument("--smooth", action="store_true", help="interpolate vertex normals")
    parser.add_argument("--width", type=positive_int, default=640)
    parser.add_argument("--height", type=positive_int, default=480)
    parser.add_argument("--region-size", type=non_negative_int, default=0,
                        help="render only the centred square of this size (the course used 201); "
                             "0 = the full frame (default)")
    headless.add_threads_argument(parser)
    parser.add_argument("--no-brute", action="store_true",
                        help="do not render without the kd-tree (the linear list)")
    parser.add_argument("--brute-limit", type=float, default=20.0,
                        help="skip the linear-list render when a probe says one frame would take "
                             "longer than this many seconds (default 20)")
    parser.add_argument("--boxes", action="store_true",
                        help="draw the tree's boxes and save the scene as DIR/scene.blend")
    parser.add_argument("--max-memory-gb", type=positive_float, default=None,
                        help="refuse to build when the estimated peak memory exceeds this many GB "
                             "(default: the memory the system has available)")
    parser.add_argument("--instancing", choices=("auto", "off"), default="auto",
                        help="auto: a two-level tree (each unique mesh once) whenever some "
                             "geometry repeats; off: every instance flattened (default auto)")
    return parser.parse_args(argv)


def prepare_scene(args):
    """Load nothing (the .blend was opened by Blender) or build the GOAL scene; describe the source."""
    if bpy.data.filepath:
        if args.goal is not None:
            raise HeadlessError("give either a .blend file or --goal, not both (the GOAL scene "
                                "would replace {})".format(bpy.data.filepath))
        return {"source": bpy.data.filepath, "goal": None}
    goal = args.goal if args.goal is not None else DEFAULT_GOAL
    if args.goal is None:
        print("kdcast_run: no .blend given: using the built-in GOAL scene, --goal {}".format(goal))
    info = goal_scene.build_goal_scene(goal)
    return {"source": "built-in GOAL scene", "goal": goal, "goal_scene": info}


def positive_float(text):
    value = float(text)
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError("must be a positive number, got {}".format(text))
    return value


def guard_memory(args, kdcast):
    """Refuse (HeadlessError) a build whose estimated peak memory exceeds what is free, before the
    export or the build allocates anything; returns the numbers for the report."""
    guard = headless.addon_module("memory_guard")
    counts = headless.addon_module("export").count_instances(bpy.context.evaluated_depsgraph_get())
    triangles, vertices = counts.triangles, counts.vertices
    limit = None if args.max_memory_gb is None else args.max_memory_gb * 1e9
    means = "is free" if limit is None else "is allowed (--max-memory-gb)"
    needed = None
    if args.instancing == "auto" and counts.repeats:
        needed = guard.instanced_memory_bytes(kdcast, counts.mesh_triangles, counts.mesh_vertices,
                                              counts.instances, smooth_normals=args.smooth,
                                              threads=args.threads)
    try:
        needed, available = guard.check(kdcast, triangles, vertices, smooth_normals=args.smooth,
                                        threads=args.threads, available=limit, available_means=means,
                                        needed=needed)
    except guard.MemoryGuardError as exc:
        raise HeadlessError(str(exc)) from exc
    return {"memory_estimate_bytes": needed, "memory_available_bytes": available,
            "memory_limit": "--max-memory-gb" if limit is not None else "available memory"}


def measure_brute(args, settings):
    """(fps or None, status line, details) for the linear list, measured or skipped with a reason."""
    if args.no_brute:
        return None, "skipped: --no-brute given", {}
    settings.accelerator = "BRUTE"
    refusal = headless.addon_module("preview").flat_memory_refusal(
        headless.require_native(), headless.session_state(), settings)
    settings.accelerator = "KDTREE"
    if refusal is not None:
        return None, "skipped: " + refusal, {}
    estimate, probe_pixels, probe_seconds = headless.estimate_brute_seconds(settings)
    details = {"brute_probe_pixels": probe_pixels, "brute_probe_seconds": probe_seconds,
               "brute_estimated_seconds": estimate}
    if estimate > args.brute_limit:
        status = ("skipped: a {}-pixel probe took {:.3g} s, so one frame would take about {:.3g} s "
                  "(over --brute-limit {:g} s); estimated FPS {:.3g} (extrapolated, not measured)"
                  .format(probe_pixels, probe_seconds, estimate, args.brute_limit, 1.0 / estimate))
        return None, status, details
    seconds = headless.render(settings, "BRUTE")
    return 1.0 / seconds, "measured: {:.3g} s per frame".format(seconds), details


def run(args):
    started = time.perf_counter()
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    for name in OUTPUT_FILES:  # never leave a previous run's files beside this run's
        path = os.path.join(out, name)
        if os.path.isfile(path):
            os.remove(path)

    headless.load_addon()
    kdcast = headless.require_native()
    source = prepare_scene(args)
    memory = guard_memory(args, kdcast)
    scene = bpy.context.scene
    settings = headless.configure(scene, shading=args.shading, smooth=args.smooth, width=args.width,
                                  height=args.height, region_size=args.region_size,
                                  threads=args.threads, cost=args.cost, cost_top=args.cost_top)
    settings.instancing = args.instancing.upper()

    headless.run_operator("build_tree")
    fps_brute, brute_status, brute_details = measure_brute(args, settings)
    # The kd-tree render comes last so "kdcast Preview" (and preview.png) shows it.
    headless.render(settings, "KDTREE")
    if args.boxes:
        headless.run_operator("show_boxes")
    headless.run_operator("write_report")  # the "kdcast Report" Text datablock

    report_module = headless.addon_module("report")
    report = report_module.build_report(bpy.context)
    report["fps_brute"] = fps_brute  # the session's value unless the probe was all there was
    report.update(source)
    report.update(brute_details)
    report.update(memory)
    report.update({
        "brute_status": brute_status,
        "region_size": args.region_size,
        "boxes": args.boxes,
        "output_folder": out,
    })

    preview = headless.save_preview_png(os.path.join(out, "preview.png"))
    files = {"preview": preview, "report_json": os.path.join(out, "report.json"),
             "report_markdown": os.path.join(out, "report.md")}
    if args.shading == "cost":
        files.update(headless.save_cost_outputs(out))
    if args.boxes:
        files["scene"] = os.path.join(out, "scene.blend")
        bpy.ops.wm.save_as_mainfile(filepath=files["scene"], copy=True, check_existing=False)
    report["files"] = files
    report["run_seconds"] = time.perf_counter() - started

    with open(files["report_json"], "w", encoding="utf-8") as handle:
        json.dump(report, handle, indent=2)
        handle.write("\n")
    markdown = report_module.to_markdown(report) + run_section(report)
    with open(files["report_markdown"], "w", encoding="utf-8") as handle:
        handle.write(markdown)
    return report


def run_section(report):
    lines = ["", "## Run", "",
             "- Scene: {}{}".format(report["source"],
                                    " (GOAL {})".format(report["goal"]) if report.get("goal") else ""),
             "- Without the kd-tree: {}".format(report["brute_status"])]
    lines += ["- {}: `{}`".format(key.replace("_", " "), path) for key, path in report["files"].items()]
    return "\n".join(lines) + "\n"


def main():
    try:
        args = parse_arguments(headless.script_arguments())
        report = run(args)
    except HeadlessError as exc:
        print("kdcast_run: error: {}".format(exc), file=sys.stderr)
        sys.exit(1)
    except SystemExit:
        raise
    except BaseException:
        traceback.print_exc()
        print("kdcast_run: error: unexpected failure (traceback above)", file=sys.stderr)
        sys.exit(1)
    print("kdcast_run: {} triangles, {} nodes, {} leaves, depth {}-{}, built in {:.3f} s".format(
        report["triangles"], report["nodes"], report["leaves"], report["min_depth"],
        report["max_depth"], report["build_seconds"]))
    fps_brute = "{:.3g}".format(report["fps_brute"]) if report["fps_brute"] else report["brute_status"]
    if report.get("instancing") == "two-level":
        print("kdcast_run: two-level tree: {} instances of {} meshes, {} triangles stored, {} shown, "
              "{:.3g} MB".format(report["instances"], report["meshes"], report["unique_triangles"],
                                 report["shown_triangles"], report["memory_bytes"] / 1e6))
    print("kdcast_run: {} pixels: {:.3g} FPS with the kd-tree, without it: {}".format(
        report["pixels"], report["fps_kdtree"], fps_brute))
    cost = report.get("cost_view")
    if cost:
        number = headless.addon_module("cost_view").number
        print("kdcast_run: cost view: {} per pixel, legend {} .. {}, mean {:.4g}, 99th percentile "
              "{:.4g}; SAH cost predicted {}, measured {} over the {} rays that entered the tree".format(
                  cost["unit"], number(cost["range"][0]), number(cost["range"][1]), cost["mean"],
                  cost["p99"], number(cost["sah_predicted"]), number(cost["sah_measured"]),
                  cost["entered"]))
    print("kdcast_run: preview {}".format(report["files"]["preview"]))
    print("kdcast_run: report  {} and {}".format(report["files"]["report_json"],
                                                 report["files"]["report_markdown"]))


if __name__ == "__main__":
    main()
