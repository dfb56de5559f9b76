"""Benchmark of instancing: a two-level InstanceTree against the flattened scene it stands for.

    .venv/bin/python bench/bench_instancing.py [--out out/bench_instancing.json] [--counts 1,10,100,1000,10000]
                                               [--flattened-limit-gb 6] [--repeat 3] [--quick]

Scenes: 1, 10, 100, 1,000 and 10,000 instances of a real scan (the glmark2 bunny, 69,666
triangles) and of the GOAL ring (the torus of blender_scripts/goal_scene.py at GOAL=100k: 18,018
triangles), plus 400 of another scan (the glmark2 horse). Instances stand on a square grid, each
turned by a random rotation and scaled by 0.7 to 1.3 ("transformed"). The flattened scene moves
every instance's triangles to world space and builds one KdTree; it is measured where
kdcast.estimate_build_memory says it fits under --flattened-limit-gb, else reported as skipped.

Each configuration runs in a fresh process, so its peak memory is its own: the peak resident size
(Linux VmHWM) over the resident size after the imports, which includes the flattened arrays or the
instance matrices. Per configuration:

* build: seconds at 2 threads (flattened: moving the triangles + KdTree; instanced: the mesh's
  KdTree + the InstanceTree), and the peak memory;
* trace: Mrays/s at 1 thread per second of process CPU time (the work itself, even when other jobs
  share the cores; wall-clock rates are in the JSON too), best of --repeat, for the primary rays
  of a 640x480 camera that frames the grid and for shadow rays (any hit) from their hits towards a
  light (1e-3 off the surface);
* preview: kdcast.render's own seconds for a 640x480 frame at 2 threads (default shading, and with
  shadows), best of --repeat;
* instanced only: update() after moving every instance, and its share of the full build (the mesh
  tree and the InstanceTree; the JSON also has its share of the InstanceTree's build alone).

Prints a table and the issue's targets next to the measured values, and writes everything as JSON.
Nothing asserts: a benchmark, not a test.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
WIDTH, HEIGHT, FOV = 640, 480, 50.0
BUILD_THREADS, PREVIEW_THREADS, TRACE_THREADS = 2, 2, 1
# (target key, description, comparison, limit)
TARGETS = [
    ("build_1000_bunnies_s", "1,000 bunnies: build (mesh tree + InstanceTree), 2 threads", "<=", 3.0),
    ("peak_1000_bunnies_gb", "1,000 bunnies: peak memory of the build", "<=", 1.5),
    ("build_400_horses_s", "400 horses (another scan): build, 2 threads", "<=", 3.0),
    ("peak_400_horses_gb", "400 horses: peak memory", "<=", 1.5),
    ("preview_10000_bunnies_s", "10,000 bunnies (697 M triangles shown): 640x480 preview, 2 threads", "<=", 2.0),
    ("trace_100_bunnies_primary_ratio", "100 transformed bunnies: instanced / flattened Mrays/s, primary, 1 thread",
     ">=", 0.7),
    ("trace_100_bunnies_shadow_ratio", "100 transformed bunnies: instanced / flattened Mrays/s, shadow, 1 thread",
     ">=", 0.7),
    ("update_share_max", "update() after moving every instance / full build (worst scene)", "<=", 0.10),
]


# ----------------------------------------------------------------------------------------------
# Meshes and layout (run in the worker).

def ring_mesh():
    """The GOAL scene's Ring at GOAL=100k, as blender_scripts/goal_scene.py makes it (that module
    imports bpy, so its torus_segments / torus_geometry arithmetic is repeated here)."""
    import numpy as np
    spread = int(round(1.2 * 100_000))  # target_triangles(goal) - FIXED_TRIANGLES
    triangles = spread * 0.15           # SHARES["Ring"]
    minor = max(3, int(round(math.sqrt(triangles / (2 * 6)))))
    major = max(6, int(round(triangles / (2 * minor))))
    major_radius, minor_radius = 3.0, 0.55
    phi = 2.0 * np.pi * np.arange(major) / major
    theta = 2.0 * np.pi * np.arange(minor) / minor
    distance = major_radius + minor_radius * np.cos(theta)
    v = np.stack([np.outer(np.cos(phi), distance), np.outer(np.sin(phi), distance),
                  np.tile(minor_radius * np.sin(theta), (major, 1))], axis=-1).reshape(-1, 3)
    i, j = np.repeat(np.arange(major), minor), np.tile(np.arange(minor), major)
    index = lambda ii, jj: (ii % major) * minor + (jj % minor)  # noqa: E731
    a, b, c, d = index(i, j), index(i + 1, j), index(i + 1, j + 1), index(i, j + 1)
    t = np.vstack([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])
    return v.astype(np.float32), t.astype(np.int32)


def load_mesh(name):
    if name == "ring":
        return ring_mesh()
    sys.path.insert(0, HERE)
    import real_meshes
    return real_meshes.load_real_mesh(name)


def layout(vertices, n, seed=0):
    """(n, 4, 4) object -> world matrices: a square grid, random rotations, scales 0.7 to 1.3; and
    the grid's size (it is centred on the origin)."""
    import numpy as np
    sys.path.insert(0, os.path.join(HERE, "..", "tests", "native"))
    import geometry
    rng = np.random.default_rng(seed)
    centre = (vertices.min(0) + vertices.max(0)) / 2
    size = float(np.max(vertices.max(0) - vertices.min(0)))
    side = int(math.ceil(math.sqrt(n)))
    spacing = 1.6 * size
    m = np.zeros((n, 4, 4))
    m[:, 3, 3] = 1.0
    for i in range(n):
        m[i, :3, :3] = geometry.random_rotation(rng) * rng.uniform(0.7, 1.3)
        cell = np.array([i % side, i // side, 0.0]) - np.array([side - 1, side - 1, 0.0]) / 2
        m[i, :3, 3] = cell * spacing - m[i, :3, :3] @ centre
    return m, side * spacing


def camera(field):
    """(eye, target, light) framing a square field of side `field` around the origin, seen from
    above at an angle."""
    import numpy as np
    target = np.zeros(3)
    direction = np.array([-0.35, -1.0, 0.9])
    direction /= np.linalg.norm(direction)
    distance = 0.62 * field / math.tan(math.radians(FOV) / 2)
    eye = target + direction * distance
    light = target + np.array([0.3, -0.5, 1.0]) * field
    return eye, target, light


def camera_matrices(eye, target):
    """view_inverse and projection_inverse of a FOV-degree pinhole camera (vertical FOV)."""
    import numpy as np
    f = np.asarray(target, float) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, (0.0, 0.0, 1.0))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    view_inverse = np.eye(4)
    view_inverse[:3, 0], view_inverse[:3, 1], view_inverse[:3, 2], view_inverse[:3, 3] = r, u, -f, eye
    near, far, a = 0.01 * np.linalg.norm(target - eye), 10.0 * np.linalg.norm(target - eye), 1 / math.tan(math.radians(FOV) / 2)
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1] = a * HEIGHT / WIDTH, a
    p[2, 2], p[2, 3], p[3, 2] = -(far + near) / (far - near), -2 * far * near / (far - near), -1.0
    return view_inverse, np.linalg.inv(p)


def primary_rays(view_inverse, projection_inverse):
    """The renderer's primary rays of that camera (camera.hpp), one per pixel."""
    import numpy as np
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    ndc = np.stack([2 * (x.ravel() + 0.5) / WIDTH - 1, 2 * (y.ravel() + 0.5) / HEIGHT - 1,
                    -np.ones(x.size), np.ones(x.size)], axis=1)
    h = ndc @ (view_inverse @ projection_inverse).T
    near = h[:, :3] / h[:, 3:]
    eye = view_inverse[:3, 3]
    d = near - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.repeat(eye[None], len(d), 0).astype(np.float32), d.astype(np.float32)


def shadow_rays(origins, directions, hits, light, scale):
    import numpy as np
    t = np.asarray(hits.t)
    hit = np.isfinite(t)
    p = origins[hit].astype(np.float64) + directions[hit].astype(np.float64) * t[hit, None]
    to_light = light - p
    distance = np.linalg.norm(to_light, axis=1)
    l = to_light / distance[:, None]
    eps = 1e-3 * scale
    return (p + l * eps).astype(np.float32), l.astype(np.float32), (distance - 2 * eps).astype(np.float32)


# ----------------------------------------------------------------------------------------------
# One configuration, in a fresh process.

def best_of(fn, repeat):
    """(best wall seconds, best process CPU seconds, result) of `repeat` runs. At 1 thread the CPU
    time is the work itself, even when other jobs share the cores."""
    best, best_cpu, result = float("inf"), float("inf"), None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        result = fn()
        best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
    return best, best_cpu, result


def run_one(mesh_name, n, mode, repeat):
    import gc

    import numpy as np

    import kdcast
    sys.path.insert(0, HERE)
    from bench_util import peak_rss_bytes, reset_peak_rss, rss_bytes

    vertices, triangles = load_mesh(mesh_name)
    matrices, field = layout(vertices, n)
    eye, target, light = camera(field)
    view_inverse, projection_inverse = camera_matrices(eye, target)
    gc.collect()
    reset_peak_rss()
    before = rss_bytes()
    record = {"mesh": mesh_name, "instances": n, "mode": mode, "unique_triangles": len(triangles),
              "triangles_shown": n * len(triangles)}

    t0 = time.perf_counter()
    if mode == "flattened":
        world = (vertices.astype(np.float64)[None] @ matrices[:, :3, :3].transpose(0, 2, 1)
                 + matrices[:, None, :3, 3]).reshape(-1, 3).astype(np.float32)
        tris = (triangles[None].astype(np.int64) + (np.arange(n) * len(vertices))[:, None, None]).reshape(-1, 3)
        tris = tris.astype(np.int32)
        t1 = time.perf_counter()
        tree = kdcast.KdTree(world, tris, threads=BUILD_THREADS)
        t2 = time.perf_counter()
        scene = kdcast.Scene(world, tris)
        record["build"] = {"flatten_seconds": t1 - t0, "tree_seconds": t2 - t1, "seconds": t2 - t0}
        record["stats"] = dict(tree.stats)
    else:
        mesh_tree = kdcast.KdTree(vertices, triangles, threads=BUILD_THREADS)
        t1 = time.perf_counter()
        tree = kdcast.InstanceTree([mesh_tree], np.zeros(n, np.int32), matrices, threads=BUILD_THREADS)
        t2 = time.perf_counter()
        scene = kdcast.InstanceScene([(vertices, triangles)])
        record["build"] = {"mesh_tree_seconds": t1 - t0, "instance_tree_seconds": t2 - t1, "seconds": t2 - t0}
        record["stats"] = dict(tree.stats)
        record["mesh_stats"] = dict(mesh_tree.stats)
        del mesh_tree
    record["build"]["peak_bytes"] = peak_rss_bytes() - before
    record["memory_bytes"] = record["stats"]["memory_bytes"]

    origins, directions = primary_rays(view_inverse, projection_inverse)
    seconds, cpu, hits = best_of(lambda: tree.intersect(origins, directions, threads=TRACE_THREADS), repeat)
    record["primary"] = {"rays": len(origins), "mrays_per_s": len(origins) / cpu / 1e6,
                         "mrays_per_wall_s": len(origins) / seconds / 1e6,
                         "hit_fraction": float(np.mean(np.isfinite(np.asarray(hits.t))))}
    scale = float(np.max(vertices.max(0) - vertices.min(0)))
    so, sd, st = shadow_rays(origins, directions, hits, light, scale)
    seconds, cpu, occluded = best_of(lambda: tree.occluded(so, sd, st, threads=TRACE_THREADS), repeat)
    record["shadow"] = {"rays": len(so), "mrays_per_s": len(so) / max(cpu, 1e-12) / 1e6,
                        "mrays_per_wall_s": len(so) / max(seconds, 1e-12) / 1e6,
                        "occluded_fraction": float(np.mean(occluded)) if len(so) else 0.0}
    record["preview"] = {}
    for name, kw in (("default", {}), ("shadows", {"shadows": True})):
        frames = [kdcast.render(scene, tree, view_inverse, projection_inverse, WIDTH, HEIGHT, light,
                                threads=PREVIEW_THREADS, **kw)[1] for _ in range(repeat)]
        record["preview"][name] = min(frames)
    if mode == "instanced":
        # Two new layouts in turn, so every timed update moves every instance (updating twice to
        # the same transforms would time a refit that moves nothing).
        layouts = [layout(vertices, n, seed=s)[0] for s in (1, 2)]
        calls = [0]

        def update():
            tree.update(layouts[calls[0] % 2])
            calls[0] += 1
        seconds, _, _ = best_of(update, repeat)
        # Against the full build (what the scene costs without update: every mesh tree and the top
        # level), and against the InstanceTree alone (world boxes and top level, which update redoes).
        record["update"] = {"seconds": seconds, "share_of_build": seconds / record["build"]["seconds"],
                            "share_of_instance_tree_build": seconds / record["build"]["instance_tree_seconds"],
                            "top_level": tree.stats.get("top_level"), "sah_cost": tree.stats["sah_cost"]}

    record["peak_bytes"] = peak_rss_bytes() - before
    if mode == "instanced":
        # The updated tree (a refit keeps the old planes) traces at its own rate; a fresh build of
        # the same transforms beside it (after the peak memory is read: it is not the scene's).
        fresh = kdcast.InstanceTree(tree.meshes, np.zeros(n, np.int32), tree.instance_matrix, threads=BUILD_THREADS)
        for name, t in (("updated", tree), ("fresh", fresh)):
            _, cpu, _ = best_of(lambda: t.intersect(origins, directions, threads=TRACE_THREADS), repeat)
            record["update"][name + "_primary_mrays_per_s"] = len(origins) / cpu / 1e6
        record["update"]["fresh_sah_cost"] = fresh.stats["sah_cost"]
    return record


# ----------------------------------------------------------------------------------------------

def machine_info():
    import kdcast
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "kdcast": kdcast.__version__, "hardware_threads": kdcast.hardware_threads(),
            "simd_level": kdcast.simd_level(),
            "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        fields = {k.strip(): v.strip() for k, v in (line.split(":", 1) for line in lscpu.splitlines() if ":" in line)}
        info["cpu_model"], info["cpus"] = fields.get("Model name", "?"), fields.get("CPU(s)", "?")
    except (OSError, subprocess.CalledProcessError):
        info["cpu_model"], info["cpus"] = platform.processor() or "?", str(os.cpu_count())
    try:
        with open("/proc/meminfo") as f:
            info["memory_gib"] = round(int(f.readline().split()[1]) / 2**20, 1)
    except OSError:
        info["memory_gib"] = None
    return info


def flattened_estimate(mesh_name, n):
    import kdcast
    vertices, triangles = load_mesh(mesh_name)
    # The flattened arrays themselves (float32 positions, int32 triangles) and the build.
    arrays = n * (12 * len(vertices) + 12 * len(triangles))
    return arrays + kdcast.estimate_build_memory(n * len(triangles), n * len(vertices), threads=BUILD_THREADS)


def run_worker(mesh_name, n, mode, repeat):
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", mesh_name, str(n), mode, str(repeat)],
                         capture_output=True, text=True)
    if out.returncode != 0:
        return {"mesh": mesh_name, "instances": n, "mode": mode, "error": out.stderr.strip().splitlines()[-1:]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def check_targets(rows):
    def find(mesh, n, mode):
        for r in rows:
            if r["mesh"] == mesh and r["instances"] == n and mode in r and "error" not in r[mode]:
                return r[mode]
        return None
    measured = {}
    b1000, h400, b10k = find("bunny", 1000, "instanced"), find("horse", 400, "instanced"), find("bunny", 10000, "instanced")
    if b1000:
        measured["build_1000_bunnies_s"] = b1000["build"]["seconds"]
        measured["peak_1000_bunnies_gb"] = b1000["build"]["peak_bytes"] / 1e9
    if h400:
        measured["build_400_horses_s"] = h400["build"]["seconds"]
        measured["peak_400_horses_gb"] = h400["build"]["peak_bytes"] / 1e9
    if b10k:
        measured["preview_10000_bunnies_s"] = b10k["preview"]["default"]
    i100, f100 = find("bunny", 100, "instanced"), find("bunny", 100, "flattened")
    if i100 and f100:
        measured["trace_100_bunnies_primary_ratio"] = i100["primary"]["mrays_per_s"] / f100["primary"]["mrays_per_s"]
        measured["trace_100_bunnies_shadow_ratio"] = i100["shadow"]["mrays_per_s"] / f100["shadow"]["mrays_per_s"]
    shares = [r["instanced"]["update"]["share_of_build"] for r in rows if "update" in r.get("instanced", {})]
    if shares:
        measured["update_share_max"] = max(shares)
    out = []
    for key, what, op, limit in TARGETS:
        value = measured.get(key)
        met = None if value is None else (value <= limit if op == "<=" else value >= limit)
        out.append({"target": key, "description": what, "limit": f"{op} {limit}", "measured": value, "met": met})
    return out


def print_table(rows, targets, info):
    print(f"\n# Instancing: flattened KdTree vs InstanceTree")
    print(f"machine: {info['cpu_model']}, {info['cpus']} CPUs, {info.get('memory_gib')} GiB; {info['date']}; "
          f"build and preview at {BUILD_THREADS} threads (wall s), trace at {TRACE_THREADS} (Mrays per CPU s); load average "
          f"{info.get('load_average_at_start')} -> {info.get('load_average_at_end')}")
    head = (f"{'scene':8s} {'inst':>6s} {'tris shown':>12s} | {'build s':>15s} {'peak MB':>15s} "
            f"{'primary Mr/s':>13s} {'shadow Mr/s':>13s} {'preview s':>13s} {'+shadows s':>13s} | {'update s':>9s} "
            f"{'of build':>8s}   (flattened / instanced)")
    print(head)
    print("-" * len(head))

    def pair(r, get, fmt):
        def one(side):
            rec = r.get(side)
            if rec is None:
                return "-"
            if "skipped" in rec:
                return "skip"
            if "error" in rec:
                return "err"
            return format(get(rec), fmt)
        return f"{one('flattened'):>6s}/{one('instanced'):<6s}"

    for r in rows:
        inst = r.get("instanced", {})
        upd = inst.get("update")
        print(f"{r['mesh']:8s} {r['instances']:6d} {r['triangles_shown']:12,d} | "
              f"{pair(r, lambda x: x['build']['seconds'], '.2f'):>15s} "
              f"{pair(r, lambda x: x['build']['peak_bytes'] / 1e6, '.0f'):>15s} "
              f"{pair(r, lambda x: x['primary']['mrays_per_s'], '.2f'):>13s} "
              f"{pair(r, lambda x: x['shadow']['mrays_per_s'], '.2f'):>13s} "
              f"{pair(r, lambda x: x['preview']['default'], '.3f'):>13s} "
              f"{pair(r, lambda x: x['preview']['shadows'], '.3f'):>13s} | "
              f"{(format(upd['seconds'], '.4f') if upd else '-'):>9s} "
              f"{(format(100 * upd['share_of_build'], '.1f') + '%' if upd else '-'):>8s}")
    for r in rows:
        upd = r.get("instanced", {}).get("update")
        if upd and "updated_primary_mrays_per_s" in upd:
            print(f"  update {r['mesh']} x{r['instances']}: top level {upd['top_level']}, SAH cost "
                  f"{upd['sah_cost']:.1f} (fresh build {upd['fresh_sah_cost']:.1f}), primary Mr/s "
                  f"{upd['updated_primary_mrays_per_s']:.2f} (fresh build {upd['fresh_primary_mrays_per_s']:.2f})")
    skipped = [r for r in rows if "skipped" in r.get("flattened", {})]
    for r in skipped:
        print(f"  flattened {r['mesh']} x{r['instances']} skipped: {r['flattened']['skipped']}")
    print("\ntargets (measured here, not asserted):")
    for t in targets:
        value = "not measured" if t["measured"] is None else f"{t['measured']:.3f}"
        verdict = {True: "met", False: "NOT MET", None: "-"}[t["met"]]
        print(f"  {t['description']:86s} {t['limit']:>8s}  {value:>12s}  {verdict}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/bench_instancing.json", help="JSON output path (default %(default)s)")
    parser.add_argument("--counts", default="1,10,100,1000,10000", help="instance counts (default %(default)s)")
    parser.add_argument("--meshes", default="bunny,ring", help="meshes instanced at every count (default %(default)s)")
    parser.add_argument("--flattened-limit-gb", type=float, default=6.0,
                        help="build the flattened scene only where its estimated peak is below this (default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing, best kept (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="counts 1, 10 and 100, no horses, one run per timing")
    parser.add_argument("--one", nargs=4, metavar=("MESH", "N", "MODE", "REPEAT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        mesh, n, mode, repeat = args.one
        print(json.dumps(run_one(mesh, int(n), mode, int(repeat))))
        return
    counts = [int(c) for c in args.counts.split(",") if c]
    extra = [("horse", 400)]
    if args.quick:
        counts, extra, args.repeat = [c for c in counts if c <= 100], [], 1

    info = machine_info()
    info["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"kdcast {info['kdcast']} on {info['cpu_model']} ({info['cpus']} CPUs), {info['date']}")
    rows = []
    for mesh, n in [(m, c) for m in args.meshes.split(",") for c in counts] + extra:
        row = {"mesh": mesh, "instances": n}
        row["instanced"] = run_worker(mesh, n, "instanced", args.repeat)
        row["triangles_shown"] = row["instanced"].get("triangles_shown", 0)
        estimate = flattened_estimate(mesh, n)
        if estimate > args.flattened_limit_gb * 1e9:
            row["flattened"] = {"skipped": f"estimated {estimate / 1e9:.1f} GB > --flattened-limit-gb "
                                           f"{args.flattened_limit_gb}", "estimate_bytes": estimate}
        else:
            row["flattened"] = run_worker(mesh, n, "flattened", args.repeat)
            row["flattened"]["estimate_bytes"] = estimate
        rows.append(row)
        i, f = row["instanced"], row["flattened"]
        print(f"  {mesh} x{n}: instanced build {i.get('build', {}).get('seconds', float('nan')):.2f} s, "
              f"flattened {f['build']['seconds'] if 'build' in f else f.get('skipped', f.get('error'))}", flush=True)
    info["load_average_at_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    targets = check_targets(rows)
    print_table(rows, targets, info)
    result = {"benchmark": "kdcast instancing", "machine": info, "width": WIDTH, "height": HEIGHT,
              "build_threads": BUILD_THREADS, "preview_threads": PREVIEW_THREADS, "trace_threads": TRACE_THREADS,
              "repeat": args.repeat, "rows": rows, "targets": targets}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
