"""Benchmark of the kdcast core: build time, query throughput, tree statistics and memory.

    .venv/bin/python bench/bench_core.py [--out out/bench_core.json] [--quick]

For generated GOAL-like scenes of about 1k, 10k, 100k and 1M triangles (each with a small dense
sphere inside a large sparse one) and a "teapot in a stadium" scene, it measures at 1 and 2
threads: the build, closest-hit and occluded queries on coherent primary rays (a 512x512 pinhole
camera) and on random rays (origins in the scene box, uniform directions), shadow rays from the
camera's hits to a point light (occluded) and incoherent rays from those hits (closest hit, one
cosine-weighted direction around the normal, t_max = 1/4 of the diagonal; bench/ray_kinds.py). It prints a table, the
issue's targets next to the measured values, and writes everything as JSON.

Timings are the best of --repeat runs (wall clock, perf_counter), so one noisy run on a shared
machine does not decide the number. This is a benchmark, not a test: nothing here asserts.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "native"))
import geometry  # noqa: E402  (the scene generators the native tests use)

import kdcast  # noqa: E402
import ray_kinds  # noqa: E402
from bench_util import best_time, rss_bytes  # noqa: E402

THREADS = (1, 2)
ALGORITHMS = ("nlog2n", "nlogn")  # the default O(N log^2 N) sweep and the O(N log N) splice-and-merge
TARGETS = {
    "build_100k_1thread_s": ("build of ~100k triangles, 1 thread", "<=", 0.8),
    "build_1m_1thread_s": ("build of ~1M triangles, 1 thread", "<=", 8.0),
    "closest_primary_100k_1thread_mrays": ("closest hit, primary rays, ~100k triangles, 1 thread", ">=", 5.0),
    "bytes_per_triangle_max": ("memory per triangle (largest over scenes)", "<=", 120.0),
}


def machine_info():
    info = {"platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__,
            "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "kdcast": getattr(kdcast, "__version__", "?"), "hardware_threads": kdcast.hardware_threads(),
            "simd_level": kdcast.simd_level(), "simd_levels": kdcast.simd_levels()}
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        fields = dict(line.split(":", 1) for line in lscpu.splitlines() if ":" in line)
        fields = {k.strip(): v.strip() for k, v in fields.items()}
        info["cpu_model"] = fields.get("Model name", "?")
        info["cpus"] = fields.get("CPU(s)", "?")
        info["cores_per_socket"] = fields.get("Core(s) per socket", "?")
        info["threads_per_core"] = fields.get("Thread(s) per core", "?")
    except (OSError, subprocess.CalledProcessError):
        info["cpu_model"] = platform.processor() or "?"
        info["cpus"] = str(os.cpu_count())
    return info


def same_tree(a, b):
    """Whether two trees are identical: node boxes, depths, leaf flags and leaf triangle lists."""
    for x, y in zip(a.boxes(), b.boxes()):
        if not np.array_equal(x, y):
            return False
    if not np.array_equal(a.leaf_mask(), b.leaf_mask()):
        return False
    leaves = lambda t: [np.asarray(x) for x in t.leaf_triangles() if x is not None]  # noqa: E731
    la, lb = leaves(a), leaves(b)
    return len(la) == len(lb) and all(np.array_equal(x, y) for x, y in zip(la, lb))


def scenes(sizes, quick):
    out = []
    for n in sizes:
        out.append((f"goal-{n // 1000}k" if n < 10**6 else f"goal-{n // 10**6}M", lambda n=n: geometry.goal_scene(n),
                    ((0.0, -12.0, 5.0), (0.0, 0.0, 0.8))))
    stadium_n = 10_000 if quick else 100_000
    out.append((f"stadium-{stadium_n // 1000}k", lambda: geometry.teapot_in_stadium(stadium_n),
                ((0.0, -6.0, 3.0), (0.0, 0.0, 1.0))))
    return out


def run_scene(name, make_mesh, camera, args):
    mesh = make_mesh()
    vertices, triangles = mesh
    n_tri = len(triangles)
    print(f"\n{name}: {n_tri} triangles", flush=True)
    big = n_tri >= 500_000
    repeat_build = 1 if big else args.repeat

    # "build" is the default algorithm (nlog2n); "build_nlogn" the O(N log N) builder.
    record = {"scene": name, "triangles": n_tri, "build": {}, "build_nlogn": {}, "queries": {}}
    tree = None
    trees = {}
    for algorithm in ALGORITHMS:
        key = "build" if algorithm == "nlog2n" else "build_" + algorithm
        for threads in THREADS:
            tree = None  # free the previous tree so the RSS growth is this tree's
            rss_before = rss_bytes()
            seconds, cpu, tree = best_time(
                lambda: kdcast.KdTree(vertices, triangles, threads=threads, algorithm=algorithm), repeat_build)
            rss_after = rss_bytes()
            record[key][str(threads)] = {"seconds": seconds, "cpu_seconds": cpu,
                                         "stats_build_seconds": tree.stats["build_seconds"],
                                         "rss_growth_bytes": None if rss_before is None else rss_after - rss_before}
            print(f"  build {algorithm:6s} threads={threads}: {seconds:.3f} s wall, {cpu:.3f} s CPU", flush=True)
        trees[algorithm] = tree
    record["nlogn_identical"] = same_tree(trees["nlog2n"], trees["nlogn"])
    print(f"  nlogn tree identical to nlog2n tree: {record['nlogn_identical']}", flush=True)
    tree = trees.pop("nlog2n")
    trees.clear()
    stats = dict(tree.stats)
    record["stats"] = stats
    record["bytes_per_triangle"] = stats["memory_bytes"] / max(1, n_tri)
    record["references_per_triangle"] = stats["references"] / max(1, n_tri)

    if args.build_only:
        return record
    side = args.camera_size
    primary = geometry.camera_rays(camera[0], camera[1], side, side)
    lower, upper = geometry.bounds(mesh)
    rng = np.random.default_rng(1234)
    random = geometry.random_rays(rng, side * side, lower, upper, margin=0.0)
    # Secondary rays from the camera's hits (bench/ray_kinds.py): shadow rays to a point light
    # (any hit) and incoherent cosine-weighted rays, t_max = 1/4 of the diagonal (closest hit).
    secondary, _ = ray_kinds.make_rays(kdcast, vertices, triangles, primary[0], primary[1],
                                       ray_kinds.light_for(camera[0], camera[1], (0.0, 0.0, 1.0)))
    queries = [("primary", primary, np.inf, ("closest", "occluded")), ("random", random, np.inf, ("closest", "occluded")),
               ("shadow", secondary["shadow"][:2], secondary["shadow"][2], ("occluded",)),
               ("incoherent", secondary["incoherent"][:2], secondary["incoherent"][2], ("closest",))]
    for ray_kind, (o, d), t_max, kinds in queries:
        hits = tree.intersect(o, d, t_max=t_max, threads=2)
        record["queries"][f"hit_fraction_{ray_kind}"] = float(np.mean(np.asarray(hits.triangle) >= 0))
        for query in kinds:
            key = f"{query}_{ray_kind}"
            record["queries"][key] = {}
            for threads in THREADS:
                if query == "closest":
                    fn = lambda: tree.intersect(o, d, t_max=t_max, threads=threads)  # noqa: E731
                else:
                    fn = lambda: tree.occluded(o, d, t_max, threads=threads)  # noqa: E731
                seconds, cpu, _ = best_time(fn, args.repeat)
                record["queries"][key][str(threads)] = len(o) / seconds / 1e6
                if threads == 1:
                    record["queries"][key]["1_per_cpu_second"] = len(o) / cpu / 1e6
            q = record["queries"][key]
            print(f"  {key:18s} {q['1']:7.2f} Mrays/s (1 thread; {q['1_per_cpu_second']:.2f} per CPU s) "
                  f"{q['2']:7.2f} Mrays/s (2 threads)", flush=True)

    if n_tri <= 10_000:
        # The linear list on a sample of the primary rays: what the kd-tree saves.
        brute = kdcast.BruteForce(vertices, triangles)
        sample = slice(0, max(256, 4_000_000 // max(1, n_tri)))
        o, d = primary[0][sample], primary[1][sample]
        record["queries"]["brute_closest_primary"] = {
            str(t): len(o) / best_time(lambda: brute.intersect(o, d, threads=t), 1)[0] / 1e6 for t in THREADS}
    return record


def check_targets(records):
    by_size = lambda lo, hi: [r for r in records if r["scene"].startswith("goal") and lo <= r["triangles"] < hi]  # noqa: E731
    measured, cpu_based = {}, {}
    r100k = by_size(50_000, 500_000)
    r1m = by_size(500_000, 10**9)
    if r100k:
        measured["build_100k_1thread_s"] = r100k[0]["build"]["1"]["seconds"]
        cpu_based["build_100k_1thread_s"] = r100k[0]["build"]["1"]["cpu_seconds"]
        measured["closest_primary_100k_1thread_mrays"] = r100k[0]["queries"]["closest_primary"]["1"]
        cpu_based["closest_primary_100k_1thread_mrays"] = r100k[0]["queries"]["closest_primary"]["1_per_cpu_second"]
    if r1m:
        measured["build_1m_1thread_s"] = r1m[0]["build"]["1"]["seconds"]
        cpu_based["build_1m_1thread_s"] = r1m[0]["build"]["1"]["cpu_seconds"]
    measured["bytes_per_triangle_max"] = max(r["bytes_per_triangle"] for r in records)
    out = []
    for key, (what, op, limit) in TARGETS.items():
        value = measured.get(key)
        met = None if value is None else (value <= limit if op == "<=" else value >= limit)
        out.append({"target": key, "description": what, "limit": f"{op} {limit}", "measured": value,
                    "measured_from_cpu_time": cpu_based.get(key), "met": met})
    return out


def print_table(records, targets, info):
    print("\n# kdcast core benchmark")
    print(f"machine: {info['cpu_model']}, {info['cpus']} CPUs ({info.get('cores_per_socket', '?')} cores/socket, "
          f"{info.get('threads_per_core', '?')} threads/core); date {info['date']}; load average "
          f"{info.get('load_average_at_start')} -> {info.get('load_average_at_end')} (other jobs share the CPUs)")
    print("builds (s, best of --repeat; 1 thread / 2 threads); nlogn: the O(N log N) builder:")
    for r in records:
        b, c = r["build"], r["build_nlogn"]
        print(f"  {r['scene']:14s} {r['triangles']:8d}  nlog2n {b['1']['seconds']:8.3f} / {b['2']['seconds']:8.3f}"
              f"   nlogn {c['1']['seconds']:8.3f} / {c['2']['seconds']:8.3f}"
              f"   speed-up {b['1']['seconds'] / c['1']['seconds']:.2f}x / {b['2']['seconds'] / c['2']['seconds']:.2f}x"
              f"   identical tree: {'yes' if r['nlogn_identical'] else 'NO'}")
    if any("queries" not in r or not r["queries"] for r in records):
        return
    head = (f"{'scene':14s} {'tris':>8s} {'build1 s':>9s} {'build2 s':>9s} {'nodes':>9s} {'leaves':>9s} {'depth':>7s} "
            f"{'refs/tri':>8s} {'B/tri':>6s} | {'closest prim':>13s} {'occl prim':>11s} {'closest rand':>13s} "
            f"{'occl rand':>11s} {'shadow':>11s} {'incoherent':>11s}   (Mrays/s, 1 thr / 2 thr)")
    print(head)
    print("-" * len(head))
    for r in records:
        s, q = r["stats"], r["queries"]
        fmt = lambda k: f"{q[k]['1']:5.2f}/{q[k]['2']:5.2f}"  # noqa: E731
        print(f"{r['scene']:14s} {r['triangles']:8d} {r['build']['1']['seconds']:9.3f} {r['build']['2']['seconds']:9.3f} "
              f"{s['nodes']:9d} {s['leaves']:9d} {s['min_depth']:3d}-{s['max_depth']:<3d} "
              f"{r['references_per_triangle']:8.2f} {r['bytes_per_triangle']:6.1f} | {fmt('closest_primary'):>13s} "
              f"{fmt('occluded_primary'):>11s} {fmt('closest_random'):>13s} {fmt('occluded_random'):>11s} "
              f"{fmt('occluded_shadow'):>11s} {fmt('closest_incoherent'):>11s}")
    brute = [r for r in records if "brute_closest_primary" in r["queries"]]
    for r in brute:
        b = r["queries"]["brute_closest_primary"]
        print(f"  brute force on {r['scene']}: closest hit primary {b['1']:.3f} / {b['2']:.3f} Mrays/s (1 / 2 threads)")
    print("\ntargets (this machine, single thread unless stated; verdict from wall-clock time):")
    for t in targets:
        value = "not measured" if t["measured"] is None else f"{t['measured']:.3f}"
        cpu = "" if t["measured_from_cpu_time"] is None else f"(from CPU time {t['measured_from_cpu_time']:.3f})"
        verdict = {True: "met", False: "MISSED", None: "-"}[t["met"]]
        print(f"  {t['description']:55s} {t['limit']:>8s}  measured {value:>12s} {cpu:26s} {verdict}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/bench_core.json", help="JSON output path (default %(default)s)")
    parser.add_argument("--sizes", default="1000,10000,100000,1000000",
                        help="comma-separated GOAL scene sizes in triangles (default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement, best kept (default %(default)s)")
    parser.add_argument("--camera-size", type=int, default=512, help="primary rays: N x N pixels (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="small smoke run: 1k and 10k, 128x128 rays")
    parser.add_argument("--build-only", action="store_true", help="only the builds (both algorithms), no queries")
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    if args.quick:
        sizes = [s for s in sizes if s <= 10_000] or [1000]
        args.camera_size = min(args.camera_size, 128)
        args.repeat = 1

    info = machine_info()
    info["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"kdcast {info['kdcast']} on {info['cpu_model']} ({info['cpus']} CPUs), {info['date']}, "
          f"ray-packet kernel {info['simd_level']}")
    records = [run_scene(name, make, camera, args) for name, make, camera in scenes(sizes, args.quick)]
    info["load_average_at_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    targets = check_targets(records) if not args.build_only else []
    print_table(records, targets, info)

    result = {"benchmark": "kdcast core", "machine": info, "threads": list(THREADS), "repeat": args.repeat,
              "primary_rays": args.camera_size ** 2, "random_rays": args.camera_size ** 2,
              "scenes": records, "targets": targets}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
