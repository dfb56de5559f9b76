"""Embree's BVH build time on the GOAL-like scenes of bench_core.py, the yardstick of issue 8
(kdcast's build should take at most 20x Embree's at 1M triangles).

    python bench/bench_embree_build.py [--sizes 100000,1000000] [--repeat 3] [--out out/bench_embree.json]

Needs a Python with numpy and the `embreex` wheel (Embree 4, default scene flags and build quality);
kdcast is not needed. Embree builds with all the threads TBB sees: for one thread run it under
`taskset -c 0`. The build happens at the scene's first query: the time reported is that commit
(the first, single ray), apart from embreex's mesh upload, which copies the arrays in a slow loop
and is no part of Embree's build. Times are the best of --repeat, wall clock and process CPU.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "native"))
import geometry  # noqa: E402

from embreex import rtcore_scene  # noqa: E402
from embreex.mesh_construction import TriangleMesh  # noqa: E402


def embree_build_seconds(vertices, triangles):
    """(wall, CPU) seconds of the BVH build alone."""
    origin = np.zeros((1, 3), np.float32)
    direction = np.array([[0.0, 0.0, 1.0]], np.float32)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, vertices, triangles)
    c0, t0 = time.process_time(), time.perf_counter()
    scene.run(origin, direction)  # commits the scene: the BVH build
    return time.perf_counter() - t0, time.process_time() - c0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1000,10000,100000,1000000")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", default="out/bench_embree.json")
    args = parser.parse_args(argv)
    threads = len(os.sched_getaffinity(0))
    records = []
    for n in (int(s) for s in args.sizes.split(",") if s):
        vertices, triangles = geometry.goal_scene(n)
        vertices = np.ascontiguousarray(vertices, np.float32)
        triangles = np.ascontiguousarray(triangles, np.int32)
        seconds, cpu = min(embree_build_seconds(vertices, triangles) for _ in range(args.repeat))
        records.append({"triangles": len(triangles), "seconds": seconds, "cpu_seconds": cpu, "threads": threads})
        print(f"goal {n:>8d}: {len(triangles):>8d} triangles, Embree build {seconds:.4f} s wall, {cpu:.4f} s CPU "
              f"({threads} threads)", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"benchmark": "embree build", "cpus": threads, "scenes": records}, f, indent=2)


if __name__ == "__main__":
    main()
