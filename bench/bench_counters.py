"""What the traversal counters cost and what they show: queries and renders with stats off and on.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_counters.py [--scenes goal-100k,stadium-100k]
        [--rounds 5] [--threads 1] [--out out/bench_counters.json]
    .venv/bin/python bench/bench_counters.py --workload camera [--scene goal-100k] [--repeat 20]

Timing mode: for each scene it builds the tree once and makes the three ray kinds of
bench/ray_kinds.py (512 x 512 camera rays, closest hit; shadow rays to a light, any hit;
incoherent rays, closest hit), then for --rounds rounds times every query with stats=False and
with stats=True, the two in turn (which goes first alternates), and a 512 x 512 render in
simple and in cost shading. Reported: the best and median Mrays/s of each, the counted query's
slowdown, and what the counters say per ray (mean interior nodes, leaves, triangle tests), with
the SAH's cost the builder predicted next to the measured K_T * nodes + K_I * tests of the camera
rays that entered the tree. Prints a table, writes JSON and a Markdown table next to it. Nothing
here asserts.

Workload mode (--workload camera|shadow|incoherent|render) runs one uncounted query (or the
simple render) --repeat times with one thread and prints nothing but its checksum: the fixed
job to count instructions of, before and after a change, with
    valgrind --tool=callgrind --toggle-collect='*intersect_with*' --toggle-collect='*occluded_with*' \\
        --toggle-collect='*render_image*' .venv/bin/python bench/bench_counters.py --workload camera
(only the query itself is counted, not the scene's set-up), or to time under an A/B timer. It
uses no argument a kdcast without counters lacks, so the same command runs against either build.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import sys
import time

import numpy as np

BENCH = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, BENCH)
import bench_core  # noqa: E402  (machine_info)
import ray_kinds  # noqa: E402
from bench_core import geometry, kdcast  # noqa: E402

DEFAULT_SCENES = "goal-100k,stadium-100k"
CAMERA_SIZE = 512
SCENES = {
    "goal-10k": (lambda: geometry.goal_scene(10_000), (0.0, -12.0, 5.0), (0.0, 0.0, 0.8)),
    "goal-100k": (lambda: geometry.goal_scene(100_000), (0.0, -12.0, 5.0), (0.0, 0.0, 0.8)),
    "goal-1M": (lambda: geometry.goal_scene(1_000_000), (0.0, -12.0, 5.0), (0.0, 0.0, 0.8)),
    "stadium-100k": (lambda: geometry.teapot_in_stadium(100_000), (0.0, -6.0, 3.0), (0.0, 0.0, 1.0)),
}
UP = (0.0, 0.0, 1.0)


def look_at(eye, target, up=UP):
    eye = np.asarray(eye, np.float64)
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = s, u, -f, eye
    return m


def projection_inverse(fov_degrees=50.0, aspect=1.0, near=0.1, far=1000.0):
    t = 1.0 / np.tan(np.radians(fov_degrees) / 2.0)
    p = np.array([[t / aspect, 0, 0, 0], [0, t, 0, 0],
                  [0, 0, -(far + near) / (far - near), -2.0 * far * near / (far - near)], [0, 0, -1, 0]])
    return np.linalg.inv(p)


def prepare(name):
    """(mesh, tree, scene, camera matrices, light, {kind: (o, d, t_max)})."""
    make, eye, target = SCENES[name]
    vertices, triangles = make()
    tree = kdcast.KdTree(vertices, triangles)
    origins, directions = geometry.camera_rays(eye, target, CAMERA_SIZE, CAMERA_SIZE)
    light = ray_kinds.light_for(eye, target, UP)
    rays, _ = ray_kinds.make_rays(kdcast, vertices, triangles, origins, directions, light)
    camera = (look_at(eye, target), projection_inverse())
    return (vertices, triangles), tree, kdcast.Scene(vertices, triangles), camera, light, rays


def query(tree, kind, rays, threads, stats):
    o, d, t_max = rays[kind]
    extra = {"stats": True} if stats else {}  # a build without counters has no stats argument
    if kind == "shadow":
        return tree.occluded(o, d, t_max, threads=threads, **extra)
    return tree.intersect(o, d, t_max=t_max, threads=threads, **extra)


def render(scene, tree, camera, light, threads, shading):
    return kdcast.render(scene, tree, camera[0], camera[1], CAMERA_SIZE, CAMERA_SIZE, light, shading=shading,
                         threads=threads)


def timed(fn):
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def run_scene(name, args):
    mesh, tree, scene, camera, light, rays = prepare(name)
    print("\n{}: {} triangles, {} nodes".format(name, len(mesh[1]), tree.stats["nodes"]), flush=True)
    jobs = {}
    for kind in ray_kinds.KINDS:
        jobs[kind] = (len(rays[kind][0]),
                      lambda k=kind: query(tree, k, rays, args.threads, False),
                      lambda k=kind: query(tree, k, rays, args.threads, True))
    jobs["render"] = (CAMERA_SIZE * CAMERA_SIZE,
                      lambda: render(scene, tree, camera, light, args.threads, "simple"),
                      lambda: render(scene, tree, camera, light, args.threads, "cost"))
    seconds = {kind: ([], []) for kind in jobs}
    for round_index in range(args.rounds):
        for kind, (_, plain, counted) in jobs.items():
            order = (0, 1) if round_index % 2 == 0 else (1, 0)
            for which in order:
                seconds[kind][which].append(timed((plain, counted)[which]))
    record = {"scene": name, "triangles": len(mesh[1]), "nodes": tree.stats["nodes"],
              "sah_cost": tree.stats["sah_cost"], "traversal_cost": tree.stats["traversal_cost"],
              "intersection_cost": tree.stats["intersection_cost"], "kinds": {}}
    for kind, (count, _, _) in jobs.items():
        plain, counted = seconds[kind]
        entry = {"rays": count,
                 "plain_best_mrays": count / min(plain) / 1e6, "plain_median_mrays": count / statistics.median(plain) / 1e6,
                 "counted_best_mrays": count / min(counted) / 1e6,
                 "counted_median_mrays": count / statistics.median(counted) / 1e6,
                 "plain_spread": max(plain) / min(plain), "counted_spread": max(counted) / min(counted)}
        entry["counting_slowdown"] = min(counted) / min(plain)
        if kind != "render":
            counts = query(tree, kind, rays, args.threads, True)[1]
            totals = counts.totals
            entry.update({"mean_" + key: totals[key] / totals["rays"] for key in ("nodes", "leaves", "tests")})
            if kind == "camera":
                entered = (np.asarray(counts.nodes) + np.asarray(counts.leaves)) > 0
                cost = counts.cost(tree.stats["traversal_cost"], tree.stats["intersection_cost"])
                entry["entered"] = int(entered.sum())
                entry["measured_sah_cost_entered"] = float(cost[entered].mean()) if entered.any() else None
        record["kinds"][kind] = entry
    return record


def table(records, info):
    header = ("scene", "kind", "Mrays/s plain", "Mrays/s counted", "counted / plain time", "nodes / ray",
              "leaves / ray", "tests / ray")
    rows = []
    for r in records:
        for kind, e in r["kinds"].items():
            rows.append((r["scene"], kind if kind != "render" else "render (simple vs cost)",
                         "{:.3g} (median {:.3g})".format(e["plain_best_mrays"], e["plain_median_mrays"]),
                         "{:.3g} (median {:.3g})".format(e["counted_best_mrays"], e["counted_median_mrays"]),
                         "{:.2f}x".format(e["counting_slowdown"]),
                         *("{:.2f}".format(e["mean_" + k]) if "mean_" + k in e else "—"
                           for k in ("nodes", "leaves", "tests"))))
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    sah = ["", "| scene | SAH cost predicted (stats['sah_cost']) | measured K_T·nodes + K_I·tests, camera rays "
               "that entered the tree |", "|---|---|---|"]
    for r in records:
        camera = r["kinds"]["camera"]
        sah.append("| {} | {:.1f} | {} ({} rays) |".format(
            r["scene"], r["sah_cost"],
            "{:.1f}".format(camera["measured_sah_cost_entered"]) if camera["measured_sah_cost_entered"] else "—",
            camera["entered"]))
    intro = ("{} — {}, {} thread(s), SIMD {}; {} x {} camera. Best of {} rounds (median in brackets); "
             "plain = stats off, counted = stats on / cost shading.".format(
                 info["date"], info["cpu_model"], info["threads"], info["simd_level"], CAMERA_SIZE, CAMERA_SIZE,
                 info["rounds"]))
    return intro + "\n\n" + "\n".join(lines + sah) + "\n"


def workload(args):
    """One uncounted job, --repeat times, one thread: for callgrind or an A/B timer."""
    mesh, tree, scene, camera, light, rays = prepare(args.scene)
    checksum = 0
    for _ in range(args.repeat):
        if args.workload == "render":
            image, _ = render(scene, tree, camera, light, 1, "simple")
            checksum += int(np.count_nonzero(image != 0.25))
        else:
            result = query(tree, args.workload, rays, 1, False)
            hit = np.asarray(result) if args.workload == "shadow" else np.asarray(result.triangle) >= 0
            checksum += int(np.count_nonzero(hit))
    print(checksum)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=DEFAULT_SCENES, help="comma-separated: " + ", ".join(SCENES))
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default=os.path.join("out", "bench_counters.json"))
    parser.add_argument("--workload", choices=ray_kinds.KINDS + ("render",),
                        help="run one uncounted job --repeat times and print its checksum (no timing)")
    parser.add_argument("--scene", default="goal-100k", choices=sorted(SCENES), help="the workload's scene")
    parser.add_argument("--repeat", type=int, default=10, help="the workload's repetitions")
    args = parser.parse_args(argv)
    if args.workload:
        workload(args)
        return
    info = bench_core.machine_info()
    info.update(date=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                threads=args.threads, rounds=args.rounds)
    records = [run_scene(name, args) for name in args.scenes.split(",")]
    text = table(records, info)
    print("\n" + text)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as handle:
        json.dump({"machine": info, "records": records}, handle, indent=2)
        handle.write("\n")
    with open(os.path.splitext(args.out)[0] + ".md", "w", encoding="utf-8") as handle:
        handle.write(text)
    print("wrote {} and {}".format(args.out, os.path.splitext(args.out)[0] + ".md"))


if __name__ == "__main__":
    main()
