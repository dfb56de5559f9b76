"""Benchmark of the kdcast renderer: frame time and FPS with the kd-tree and with brute force.

    .venv/bin/python bench/bench_render.py [--out out/bench_render.json] [--sizes 1000,10000,100000,1000000]
                                           [--repeat 3] [--brute-limit 3] [--quick]

Scenes are GOAL-like (a floor, three spheres, a torus, a small dense sphere inside a large sparse
one, each its own object and material) of about 1k, 10k, 100k and 1M triangles. Each is rendered
from one camera framing the scene in a 1280x720 image, two ways: the course's default view (only
the centre 201x201 pixels, region=...) and the full 1280x720 frame; in every shading mode
(simple, simple+shadows, brdf, brdf+shadows, brdf+smooth normals), at 1 and 2 threads, with the
kd-tree and with brute force. Brute force runs only where a small probe predicts it finishes
within --brute-limit seconds a frame; otherwise the record says "skipped" with the prediction.

Frame times are kdcast.render's own seconds, the best of --repeat runs (at least 10 for the cheap
201x201 frames). With 1 thread the process
CPU time is recorded too: on a shared machine it is the cleaner number. Prints a table, the
issue's targets next to the measured values, and writes everything as JSON. Nothing asserts.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "native"))
import geometry  # noqa: E402  (the scene generators the native tests use)

import kdcast  # noqa: E402

WIDTH, HEIGHT = 1280, 720
CENTRE = 201
THREADS = (1, 2)
MODES = {
    "simple": dict(shading="simple"),
    "simple+shadows": dict(shading="simple", shadows=True),
    "brdf": dict(shading="brdf"),
    "brdf+shadows": dict(shading="brdf", shadows=True),
    "brdf+smooth": dict(shading="brdf", smooth_normals=True),
}
LIGHT = (3.0, -3.0, 8.0)


def centre_region(size=CENTRE):
    x0, y0 = (WIDTH - size) // 2, (HEIGHT - size) // 2
    return (x0, y0, x0 + size, y0 + size)


VIEWS = {"centre 201x201": centre_region(), "1280x720": None}
TARGETS = [
    # (description, scene size, view, mode, accel, threads, quantity, comparison, value)
    ("201x201, ~100k triangles, simple, kd-tree, 1 thread", 100_000, "centre 201x201", "simple", "kdtree", 1,
     "fps", ">=", 50.0),
    ("1280x720 with shadows, ~1M triangles, kd-tree, 2 threads", 1_000_000, "1280x720", "simple+shadows", "kdtree",
     2, "seconds", "<=", 1.0),
]


# ---------------------------------------------------------------------------------------------
# Scenes and camera.

def _sphere(triangles, radius, centre):
    rings = max(3, int(round(math.sqrt(max(triangles, 1) / 4.0))))
    return geometry.uv_sphere(2 * rings, rings, radius, centre)


def bench_scene(triangles):
    """(vertices, triangles, triangle_object, diffuse, specular, shininess) of about `triangles`."""
    share = lambda f: max(8, int(triangles * f))  # noqa: E731
    cells = max(1, int(round(math.sqrt(share(0.05) / 2))))
    torus_major = max(6, int(round(math.sqrt(share(0.15) / 2 * 3))))
    parts = [geometry.grid_patch(cells, (-6.0, -6.0, 0.0), (12.0, 0.0, 0.0), (0.0, 12.0, 0.0)),
             _sphere(share(0.2), 1.0, (-2.5, 0.0, 1.0)),
             _sphere(share(0.1), 0.6, (0.0, -2.5, 0.6)),
             _sphere(share(0.1), 0.8, (2.5, 2.0, 0.8)),
             geometry.torus(torus_major, max(3, share(0.15) // (2 * torus_major)), 1.0, 0.25, (0.0, 2.5, 0.5)),
             _sphere(200, 1.5, (2.5, -2.0, 1.6)),   # large and sparse ...
             _sphere(share(0.4), 0.3, (2.5, -2.0, 1.6))]  # ... around a small dense one
    objects = np.concatenate([np.full(len(p[1]), i, dtype=np.int32) for i, p in enumerate(parts)])
    v, t = geometry.combine(*parts)
    rng = np.random.default_rng(1)
    n = len(parts)
    return v, t, objects, rng.uniform(0.2, 0.9, (n, 3)), rng.uniform(0.02, 0.5, (n, 3)), rng.uniform(4, 100, n)


def vertex_normals(v, t):
    """Area-weighted vertex normals (what smooth shading in Blender gives)."""
    c = v.astype(np.float64)[t]
    face = np.cross(c[:, 2] - c[:, 0], c[:, 1] - c[:, 0])
    n = np.zeros((len(v), 3))
    for k in range(3):
        np.add.at(n, t[:, k], face)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(length > 0, length, 1.0)).astype(np.float32)


def camera_matrices():
    """View inverse (camera-to-world) and projection inverse of the benchmark camera."""
    eye, target, up = np.array([0.0, -9.0, 6.0]), np.array([0.0, 0.0, 0.8]), np.array([0.0, 0.0, 1.0])
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    view_inverse = np.eye(4)
    view_inverse[:3, 0], view_inverse[:3, 1], view_inverse[:3, 2], view_inverse[:3, 3] = s, u, -f, eye
    fov, near, far, aspect = 0.8, 0.1, 100.0, WIDTH / HEIGHT
    t = 1.0 / math.tan(fov / 2)
    proj = np.array([[t / aspect, 0, 0, 0], [0, t, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
    return view_inverse, np.linalg.inv(proj)


# ---------------------------------------------------------------------------------------------
# Measurement.

def machine_info():
    info = {"platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__,
            "kdcast": getattr(kdcast, "__version__", "?"), "hardware_threads": kdcast.hardware_threads(),
            "simd_level": kdcast.simd_level(),
            "cpu_model": "?", "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def timed_render(scene, accel, cam, region, mode, threads, repeat):
    """(best render seconds, process CPU seconds of that run)."""
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        _, seconds = kdcast.render(scene, accel, cam[0], cam[1], WIDTH, HEIGHT, LIGHT, region=region,
                                   threads=threads, **MODES[mode])
        cpu = time.process_time() - c0
        if seconds < best:
            best, best_cpu = seconds, cpu
    return best, best_cpu


def predict_brute(scene, brute, cam, region, mode, threads, triangles):
    """Frame time of brute force extrapolated from a small probe at the view's centre (16x16
    pixels, 4x4 on big scenes so the probe itself stays well under a second)."""
    x0, y0, x1, y1 = region or (0, 0, WIDTH, HEIGHT)
    cx, cy = (x0 + x1) // 2, (y0 + y1) // 2
    half = 8 if triangles <= 50_000 else 2
    probe = (cx - half, cy - half, cx + half, cy + half)
    _, seconds = kdcast.render(scene, brute, cam[0], cam[1], WIDTH, HEIGHT, LIGHT, region=probe, threads=threads,
                               **MODES[mode])
    return seconds * (x1 - x0) * (y1 - y0) / (2 * half) ** 2


def camera_rays(cam, region):
    """The renderer's primary rays (pixel centres, unprojected at the near plane), as float32 arrays."""
    x0, y0, x1, y1 = region or (0, 0, WIDTH, HEIGHT)
    m = cam[0] @ cam[1]
    i, j = np.meshgrid(np.arange(x0, x1), np.arange(y0, y1))
    ndc = np.stack([2.0 * (i + 0.5) / WIDTH - 1.0, 2.0 * (j + 0.5) / HEIGHT - 1.0, -np.ones(i.shape), np.ones(i.shape)], -1)
    h = ndc.reshape(-1, 4) @ m.T
    near = h[:, :3] / h[:, 3:]
    eye = cam[0][:3, 3]
    d = near - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.ascontiguousarray(np.broadcast_to(eye, d.shape), dtype=np.float32), d.astype(np.float32)


def time_intersect(tree, rays, threads, repeat):
    """Best wall seconds of tree.intersect on the frame's primary rays alone: the core's share."""
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        tree.intersect(rays[0], rays[1], threads=threads)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best, best_cpu = wall, cpu
    return best, best_cpu


def run_scene(size, args, cam):
    v, t, obj, kd, ks, alpha = bench_scene(size)
    scene = kdcast.Scene(v, t, obj, kd, ks, alpha, vertex_normals=vertex_normals(v, t))
    t0 = time.perf_counter()
    tree = kdcast.KdTree(v, t)
    build = time.perf_counter() - t0
    brute = kdcast.BruteForce(v, t)
    print(f"scene ~{size}: {len(t)} triangles, tree built in {build:.2f} s ({tree.stats['nodes']} nodes)", flush=True)
    records = []
    for view, region in VIEWS.items():
        pixels = (region[2] - region[0]) * (region[3] - region[1]) if region else WIDTH * HEIGHT
        # Small frames are cheap: take the best of many so a moment of load on a shared machine
        # does not decide the number.
        repeat = max(args.repeat, 10) if pixels < 100_000 else args.repeat
        rays = camera_rays(cam, region)
        for threads in THREADS:
            seconds, cpu = time_intersect(tree, rays, threads, repeat)
            records.append(dict(scene=f"goal-{size}", requested=size, triangles=len(t), build_seconds=build, view=view,
                                width=WIDTH, height=HEIGHT, region=region, pixels=pixels, mode="tree.intersect only",
                                accel="kdtree", threads=threads, skipped=False, seconds=seconds, fps=1.0 / seconds,
                                mrays_primary=pixels / seconds / 1e6, cpu_seconds=cpu,
                                fps_cpu_time=(1.0 / cpu if threads == 1 and cpu > 0 else None)))
        for mode in MODES:
            for accel_name, accel in (("kdtree", tree), ("brute", brute)):
                for threads in THREADS:
                    rec = dict(scene=f"goal-{size}", requested=size, triangles=len(t), build_seconds=build, view=view,
                               width=WIDTH, height=HEIGHT, region=region, pixels=pixels, mode=mode, accel=accel_name,
                               threads=threads)
                    if accel_name == "brute":
                        predicted = predict_brute(scene, brute, cam, region, mode, threads, len(t))
                        rec["predicted_seconds"] = predicted
                        if predicted > args.brute_limit:
                            rec.update(skipped=True, seconds=None, fps=None, cpu_seconds=None)
                            records.append(rec)
                            continue
                    seconds, cpu = timed_render(scene, accel, cam, region, mode, threads,
                                                1 if accel_name == "brute" else repeat)
                    rec.update(skipped=False, seconds=seconds, fps=1.0 / seconds, cpu_seconds=cpu,
                               mrays_primary=pixels / seconds / 1e6)
                    if threads == 1:
                        rec["fps_cpu_time"] = 1.0 / cpu if cpu > 0 else None
                    records.append(rec)
    return records


# ---------------------------------------------------------------------------------------------
# Report.

def find(records, size, view, mode, accel, threads):
    for r in records:
        if (r["requested"], r["view"], r["mode"], r["accel"], r["threads"]) == (size, view, mode, accel, threads):
            return r
    return None


def check_targets(records):
    out = []
    for desc, size, view, mode, accel, threads, quantity, cmp, value in TARGETS:
        r = find(records, size, view, mode, accel, threads)
        measured = r[quantity] if r and not r.get("skipped") else None
        met = None if measured is None else (measured >= value if cmp == ">=" else measured <= value)
        entry = dict(target=desc, quantity=quantity, comparison=cmp, value=value, measured=measured, met=met)
        if r and threads == 1 and r.get("fps_cpu_time"):
            entry["measured_cpu_time_fps"] = r["fps_cpu_time"]
        out.append(entry)
    return out


def fmt_cell(r):
    if r is None:
        return "-"
    if r.get("skipped"):
        return f"skip(~{r['predicted_seconds']:.0f}s)"
    return f"{r['fps']:.1f}"


def print_table(records, targets, info):
    print()
    print(f"kdcast render benchmark, {info['date']}, {info['cpu_model']}, {info['hardware_threads']} hardware threads, "
          f"ray-packet kernel {info['simd_level']}")
    print("FPS = 1 / frame seconds (best of the runs); brute force skipped where predicted too slow;")
    print("'tree.intersect only' is the same primary rays through KdTree.intersect, without shading;")
    print("(cpu) = 1 / process CPU seconds of the 1-thread frame: less sensitive to other jobs on the machine")
    header = (f"{'scene':>12} {'triangles':>9} {'view':>15} {'mode':>20} | {'kd 1t':>8} {'(cpu)':>8} {'kd 2t':>8} | "
              f"{'brute 1t':>11} {'brute 2t':>11}")
    print(header)
    print("-" * len(header))
    sizes = sorted({r["requested"] for r in records})
    for size in sizes:
        tris = next(r["triangles"] for r in records if r["requested"] == size)
        for view in VIEWS:
            for mode in ("tree.intersect only",) + tuple(MODES):
                cells = [fmt_cell(find(records, size, view, mode, a, th)) for a in ("kdtree", "brute") for th in THREADS]
                one = find(records, size, view, mode, "kdtree", 1)
                cpu = f"{one['fps_cpu_time']:.1f}" if one and one.get("fps_cpu_time") else "-"
                print(f"{'goal-' + str(size):>12} {tris:>9} {view:>15} {mode:>20} | {cells[0]:>8} {cpu:>8} {cells[1]:>8} | "
                      f"{cells[2]:>11} {cells[3]:>11}")
    print()
    for t in targets:
        measured = "not run" if t["measured"] is None else f"{t['measured']:.3g}"
        status = "n/a" if t["met"] is None else ("met" if t["met"] else "NOT met")
        cpu = f" (cpu-time fps {t['measured_cpu_time_fps']:.3g})" if t.get("measured_cpu_time_fps") else ""
        print(f"target: {t['target']}: {t['quantity']} {t['comparison']} {t['value']}  measured {measured}{cpu}  [{status}]")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/bench_render.json", help="JSON output path (default %(default)s)")
    parser.add_argument("--sizes", default="1000,10000,100000,1000000",
                        help="comma-separated scene sizes in triangles (default %(default)s; drop 1000000 to skip "
                             "the slow 1M build)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement, best kept (default %(default)s)")
    parser.add_argument("--brute-limit", type=float, default=3.0,
                        help="skip brute force when a frame is predicted to take longer, seconds (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="smoke run: 1k and 10k triangles, 1 repeat")
    args = parser.parse_args(argv)
    sizes = [1000, 10000] if args.quick else [int(s) for s in args.sizes.split(",") if s.strip()]
    if args.quick:
        args.repeat = 1
    info = machine_info()
    cam = camera_matrices()
    records = []
    for size in sizes:
        records += run_scene(size, args, cam)
    info["load_average_at_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    targets = check_targets(records)
    print_table(records, targets, info)
    out = dict(benchmark="kdcast render", machine=info, width=WIDTH, height=HEIGHT, centre_region=centre_region(),
               light=LIGHT, modes=MODES, threads=list(THREADS), repeat=args.repeat, brute_limit_seconds=args.brute_limit,
               records=records, targets=targets)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
