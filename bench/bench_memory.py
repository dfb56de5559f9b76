"""Peak memory of kd-tree builds, measured: the numbers behind kdcast.estimate_build_memory.

    .venv/bin/python bench/bench_memory.py [--out out/bench_memory.json] [--quick]

Each build runs in a fresh process: the mesh is made, the peak resident size is reset
(/proc/self/clear_refs), the tree is built and the new peak read (VmHWM). The growth over the
resident size before the build is what the build needed; what stays resident afterwards is the
tree. Scenes: GOAL-like scenes of 10k to 2M triangles, a random soup (heavy overlap: many
references per triangle), a teapot in a stadium, the glmark2 bunny, and InstanceTrees of 1,000
and 100,000 bunnies. Every build at 1 and 2 threads, KdTree with both algorithms.

It prints, per build, the bytes per triangle and per reference of the peak, next to what
kdcast.estimate_build_memory says, as a memory guard asks before a build (references unknown) and
knowing them (est/peak and known refs: each should stay above 1), and writes everything as JSON.
Linux only (it reads /proc). Nothing asserts.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "native"))


def scenes(quick):
    goal = [10_000, 100_000] if quick else [10_000, 100_000, 1_000_000, 2_000_000]
    out = [(f"goal-{n // 1000}k", "goal", n) for n in goal]
    out += [("soup-50k", "soup", 50_000), ("stadium-100k", "stadium", 100_000), ("bunny", "bunny", 0)]
    out += [("bunny-x1000", "bunny_instances", 1000)]
    if not quick:
        out += [("bunny-x100000", "bunny_instances", 100_000)]
    return out


def make(kind, n):
    import numpy as np

    import geometry
    if kind == "goal":
        return geometry.goal_scene(n)
    if kind == "soup":
        return geometry.random_soup(np.random.default_rng(1), n, 0.2)
    if kind == "stadium":
        return geometry.teapot_in_stadium(n)
    sys.path.insert(0, HERE)
    import real_meshes
    return real_meshes.load_real_mesh("bunny")


def measure(kind, n, algorithm, threads):
    """One build in this process: {triangles, vertices, references, peak_bytes, kept_bytes, ...}."""
    import gc

    import numpy as np

    import kdcast
    from bench_util import peak_rss_bytes, reset_peak_rss, rss_bytes
    vertices, triangles = make(kind, n)
    vertices, triangles = np.ascontiguousarray(vertices, np.float32), np.ascontiguousarray(triangles, np.int32)
    matrices = None
    if kind == "bunny_instances":
        rng = np.random.default_rng(0)
        side = int(np.ceil(np.sqrt(n)))
        matrices = np.stack([np.eye(4)] * n)
        matrices[:, 0, 3] = np.arange(n) % side * 3.0
        matrices[:, 1, 3] = np.arange(n) // side * 3.0
        matrices[:, :3, :3] *= rng.uniform(0.7, 1.3, (n, 1, 1))
    gc.collect()
    if not reset_peak_rss():
        raise SystemExit("cannot reset the peak resident size (/proc/self/clear_refs): Linux 4.0+ only")
    before = rss_bytes()
    if matrices is None:
        tree = kdcast.KdTree(vertices, triangles, algorithm=algorithm, threads=threads)
        references, memory = tree.stats["references"], tree.stats["memory_bytes"]
        instances, meshes = 0, [(len(triangles), len(vertices))]
    else:
        mesh = kdcast.KdTree(vertices, triangles, algorithm=algorithm, threads=threads)
        tree = kdcast.InstanceTree([mesh], np.zeros(n, np.int32), matrices, threads=threads)
        del mesh
        references, memory = tree.meshes[0].stats["references"], tree.stats["memory_bytes"]
        instances, meshes = n, [(len(triangles), len(vertices))]
    peak = peak_rss_bytes() - before
    kept = rss_bytes() - before
    # As the memory guard asks before a build: references unknown; and knowing them.
    estimate = kdcast.estimate_build_memory([f for f, _ in meshes], [v for _, v in meshes],
                                            instances=instances if matrices is not None else None,
                                            algorithm=algorithm, threads=threads)
    estimate_known = kdcast.estimate_build_memory([f for f, _ in meshes], [v for _, v in meshes],
                                                  references=[references],
                                                  instances=instances if matrices is not None else None,
                                                  algorithm=algorithm, threads=threads)
    return {"triangles": len(triangles), "vertices": len(vertices), "references": references,
            "instances": instances, "memory_bytes": memory, "peak_bytes": peak, "kept_bytes": kept,
            "estimate_bytes": estimate, "estimate_known_references_bytes": estimate_known}


def machine():
    info = {"platform": platform.platform(), "python": platform.python_version()}
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        fields = {k.strip(): v.strip() for k, v in (line.split(":", 1) for line in lscpu.splitlines() if ":" in line)}
        info["cpu_model"] = fields.get("Model name", "?")
        info["cpus"] = fields.get("CPU(s)", "?")
    except (OSError, subprocess.CalledProcessError):
        info["cpu_model"], info["cpus"] = platform.processor() or "?", str(os.cpu_count())
    with open("/proc/meminfo") as f:
        info["memory_gib"] = round(int(f.readline().split()[1]) / 2**20, 1)
    return info


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/bench_memory.json", help="JSON output path (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="small scenes only")
    parser.add_argument("--one", nargs=4, metavar=("KIND", "N", "ALGORITHM", "THREADS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        kind, n, algorithm, threads = args.one
        print(json.dumps(measure(kind, int(n), algorithm, int(threads))))
        return

    info = machine()
    info["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"kd-tree build memory on {info['cpu_model']} ({info['cpus']} CPUs, {info['memory_gib']} GiB), {info['date']}")
    head = (f"{'scene':15s} {'alg':6s} {'thr':>3s} {'triangles':>10s} {'refs/tri':>8s} {'peak MB':>9s} "
            f"{'B/tri':>7s} {'B/ref':>7s} {'kept MB':>8s} {'estimate MB':>11s} {'est/peak':>8s} {'known refs':>10s}")
    print(head)
    print("-" * len(head))
    records = []
    for name, kind, n in scenes(args.quick):
        algorithms = ("nlog2n",) if kind == "bunny_instances" else ("nlog2n", "nlogn")
        for algorithm in algorithms:
            for threads in (1, 2):
                out = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", kind, str(n), algorithm,
                                      str(threads)], capture_output=True, text=True, check=True).stdout
                r = json.loads(out.strip().splitlines()[-1])
                r.update(scene=name, algorithm=algorithm, threads=threads)
                records.append(r)
                print(f"{name:15s} {algorithm:6s} {threads:3d} {r['triangles']:10d} "
                      f"{r['references'] / max(1, r['triangles']):8.2f} {r['peak_bytes'] / 1e6:9.1f} "
                      f"{r['peak_bytes'] / max(1, r['triangles']):7.1f} {r['peak_bytes'] / max(1, r['references']):7.1f} "
                      f"{r['kept_bytes'] / 1e6:8.1f} {r['estimate_bytes'] / 1e6:11.1f} "
                      f"{r['estimate_bytes'] / max(1, r['peak_bytes']):8.2f} "
                      f"{r['estimate_known_references_bytes'] / max(1, r['peak_bytes']):10.2f}", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"benchmark": "kdcast build memory", "machine": info, "builds": records}, f, indent=2)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
