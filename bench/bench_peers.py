"""kdcast side by side with other ray casters: same triangles, same rays, same thread count.

    bash bench/setup_bench.sh                                    # once: .venv-bench with the peers
    OPENBLAS_NUM_THREADS=1 .venv-bench/bin/python bench/bench_peers.py [--quick] [--scenes a,b]
        [--repeat 3] [--inner 3] [--threads 1,2] [--out out/bench_peers.json] [--no-blender]
    .venv-bench/bin/python bench/bench_peers.py --tables-from out/bench_peers.json --out other.json

Peers: kdcast's KdTree; Embree 4 through `embreex` (its single-ray `run`: a loop of
rtcIntersect1/rtcOccluded1, robust scene flag, like kdcast's watertight test); Open3D's
`RaycastingScene` (Embree inside, batched, nthreads=); kdcast's own BruteForce on scenes up to
10k triangles (on an evenly spread subset of the rays); and, when `blender` is on PATH, inside one
Blender process `mathutils.bvhtree.BVHTree` (FromPolygons + the Python loop of `ray_cast` a
Blender user writes), `scene.ray_cast` on a mesh object made from the same arrays, and kdcast's
bundled module (blender_scripts/bench_mathutils.py).

Scenes: the GOAL scenes (bench_core's, 1k ... 1M triangles), the "teapot in a stadium" and real
scanned meshes from Debian's glmark2-data (the Stanford bunny, a horse, a cat, an
asteroid; bench/real_meshes.py).
Rays (bench/ray_kinds.py): 512 x 512 primary rays of a pinhole camera (closest hit); for occlusion
one shadow ray per primary hit toward a point light (origin: the hit point moved back along the
primary ray by 1e-4 of its t; direction: light - origin, unnormalised; t_max = 1, so a ray is
blocked when anything lies between the point and the light); and one incoherent ray per primary
hit (closest hit): a cosine-weighted direction around the geometric normal, from the shadow ray's
origin, t_max = 1/4 of the scene diagonal. The driver computes the secondary rays once, with
kdcast, and writes triangles and the three ray sets to a cached .npz that every peer reads.

Protocol: for every scene, repeat R times: for each thread count, each peer runs in a fresh
process (the order of the peers rotates between repeats), pinned with sched_setaffinity to that
many CPUs (so the TBB pools of Embree and Open3D see that many) and told the count where it takes
one. A process builds once (timed, including a first one-ray query, since Embree commits lazily,
and the RSS growth it caused) and runs each query `--inner` times, keeping the best. Reported:
the best over the R processes (the JSON has every run). Agreement with Embree on the primary
rays: hit/miss agreement, the same triangle where both hit, |t| error where both hit; and on the
shadow rays, the fraction of equal occluded answers.

Writes the table to stdout, all numbers to JSON (default out/bench_peers.json) and Markdown
tables of the measurements and of the kdcast/peer ratios next to the issue's targets
(out/bench_peers.md, for docs/benchmarks.md, heading "Peers"). Nothing here asserts: it is a
benchmark, not a test.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

BENCH = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(BENCH)
sys.path.insert(0, BENCH)
import bench_core  # noqa: E402  (the GOAL and stadium scenes, machine_info; imports tests/native/geometry)
import ray_kinds  # noqa: E402
import real_meshes  # noqa: E402
from bench_core import geometry, kdcast  # noqa: E402

PY_PEERS = ("kdcast", "embreex", "open3d", "brute")
BLENDER_PEERS = ("mathutils", "scene_ray_cast", "kdcast_blender")
BRUTE_MAX_TRIANGLES = 10_000
# Peers that answer only a subset of the rays: how many triangle tests (brute) or rays (Blender's
# Python loops) one query may cost, so a scene's run stays in seconds.
BRUTE_TESTS_BUDGET = 2e7
BLENDER_RAY_BUDGET = {"mathutils": 65_536, "scene_ray_cast": 8_192}
# Real meshes: the view direction (from the centre toward the eye) and the mesh's up axis.
REAL_VIEWS = {"bunny": ((0.3, 0.35, 1.0), (0.0, 1.0, 0.0)), "horse": ((0.45, 0.3, 1.0), (0.0, 1.0, 0.0)),
              "cat": ((0.45, 0.3, 1.0), (0.0, 1.0, 0.0)), "asteroid": ((0.3, 0.35, 1.0), (0.0, 1.0, 0.0))}


# ----------------------------------------------------------------------------------------------
# Scenes: mesh + camera + light, written once to an .npz every peer reads.

def scene_specs(names, quick):
    """name -> (make_mesh, eye, target, up) for the requested scene names."""
    sizes = [1000, 10_000] if quick else [1000, 10_000, 100_000, 1_000_000]
    specs = {}
    for name, make, (eye, target) in bench_core.scenes(sizes, quick):
        specs[name] = (make, eye, target, (0.0, 0.0, 1.0))
    for name, (view, up) in REAL_VIEWS.items():
        specs[name] = (lambda name=name: real_meshes.load_real_mesh(name), None, None, up)
    unknown = [n for n in names if n not in specs] if names else []
    if unknown:
        raise SystemExit("bench_peers: unknown scene(s) {}; known: {}".format(", ".join(unknown), ", ".join(specs)))
    return {n: specs[n] for n in (names or specs)}


def frame_mesh(mesh, view, up, fov_degrees=50.0, closeness=0.7):
    """(eye, target) of a camera looking at the mesh's box centre along -view, from `closeness`
    times the distance at which the box's bounding sphere would just fill the field of view (the
    sphere is loose around a scanned shape)."""
    lower, upper = geometry.bounds(mesh)
    centre, radius = (lower + upper) / 2, np.linalg.norm(upper - lower) / 2
    view = np.asarray(view, dtype=np.float64) / np.linalg.norm(view)
    return tuple(centre + view * closeness * radius / math.sin(math.radians(fov_degrees / 2))), tuple(centre)


def write_scene(path, name, spec, side):
    make, eye, target, up = spec
    mesh = make()
    if eye is None:
        eye, target = frame_mesh(mesh, REAL_VIEWS[name][0], up)
    origins, directions = geometry.camera_rays(eye, target, side, side, up=up)
    light = ray_kinds.light_for(eye, target, up)
    rays, hit_fraction = ray_kinds.make_rays(kdcast, mesh[0], mesh[1], origins, directions, light)
    (so, sd, st), (io, idir, it) = rays["shadow"], rays["incoherent"]
    np.savez(path, vertices=mesh[0], triangles=mesh[1], origins=origins, directions=directions,
             shadow_origins=so, shadow_directions=sd, shadow_t_max=np.float64(st),
             incoherent_origins=io, incoherent_directions=idir, incoherent_t_max=np.float64(it),
             eye=np.asarray(eye), target=np.asarray(target), up=np.asarray(up), light=light,
             hit_fraction=np.float64(hit_fraction))


def scene_file(cache, name, spec, side, fresh):
    path = os.path.join(cache, "{}-{}-v2.npz".format(name, side))  # v2: with the incoherent rays
    if fresh or not os.path.isfile(path):
        print("  writing {}".format(os.path.relpath(path)), flush=True)
        write_scene(path, name, spec, side)
    with np.load(path) as f:
        return path, {"triangles": int(len(f["triangles"])), "primary_rays": int(len(f["origins"])),
                      "shadow_rays": int(len(f["shadow_origins"])), "hit_fraction": float(f["hit_fraction"]),
                      "diagonal": float(np.linalg.norm(np.ptp(f["vertices"].astype(np.float64), axis=0)))}


# ----------------------------------------------------------------------------------------------
# Running the children.

def child_env():
    env = dict(os.environ)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    return env


def run_pinned(command, threads, timeout):
    """Runs `command` pinned to the first `threads` CPUs this process may use; (ok, output)."""
    cpus = sorted(os.sched_getaffinity(0))[:threads]
    try:
        proc = subprocess.run(command, preexec_fn=lambda: os.sched_setaffinity(0, cpus), env=child_env(),
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, "timed out after {} s".format(timeout)
    return proc.returncode == 0, (proc.stdout + proc.stderr).strip()


def read_result(path):
    with np.load(path) as f:
        result = {key: f[key] for key in f.files}
    result["meta"] = json.loads(str(result["meta"]))
    return result


def run_python_peer(peer, scene_path, info, threads, work, args):
    out = os.path.join(work, "{}-{}.npz".format(peer, threads))
    budget = None
    if peer == "brute":
        budget = max(1024, int(BRUTE_TESTS_BUDGET / max(1, info["triangles"])))
    command = [sys.executable, os.path.join(BENCH, "peer_runners.py"), peer, scene_path, out,
               "--threads", str(threads), "--inner", str(1 if peer == "brute" else args.inner)]
    if budget is not None:
        command += ["--ray-budget", str(budget)]
    ok, output = run_pinned(command, threads, args.timeout)
    return {peer: read_result(out)} if ok else {peer: {"error": output.splitlines()[-1] if output else "failed"}}


def run_blender(blender, scene_path, work, args):
    out = os.path.join(work, "blender.json")
    command = [blender, "-b", "--factory-startup", "--python-exit-code", "1", "-P",
               os.path.join(REPO, "blender_scripts", "bench_mathutils.py"), "--", scene_path, out,
               "--inner", str(args.inner), "--mathutils-rays", str(BLENDER_RAY_BUDGET["mathutils"]),
               "--scene-rays", str(BLENDER_RAY_BUDGET["scene_ray_cast"])]
    ok, output = run_pinned(command, 1, args.timeout)
    results = {}
    summary = json.load(open(out)) if ok and os.path.isfile(out) else {}
    for peer in BLENDER_PEERS:
        entry = summary.get(peer, {})
        if entry.get("result"):
            results[peer] = read_result(entry["result"])
        else:
            reason = entry.get("skipped") or (output.splitlines()[-1] if output else "blender failed")
            results[peer] = {"error": reason}
    return results


# ----------------------------------------------------------------------------------------------
# Agreement with Embree and the summary of the repeats.

def agreement(result, reference):
    """Closest-hit and occlusion agreement of `result` with `reference` on the rays both answered."""
    out = {}
    common, ia, ib = np.intersect1d(result["closest_index"], reference["closest_index"], return_indices=True)
    if len(common):
        ta, tb = result["triangle"][ia], reference["triangle"][ib]
        ha, hb = ta >= 0, tb >= 0
        both = ha & hb
        dt = np.abs(result["t"][ia][both] - reference["t"][ib][both])
        out.update({"rays": int(len(common)), "hit_miss": float(np.mean(ha == hb)),
                    "same_triangle": float(np.mean(ta[both] == tb[both])) if both.any() else None,
                    "t_error_max": float(dt.max()) if len(dt) else None,
                    "t_error_mean": float(dt.mean()) if len(dt) else None})
    if "occluded" in result and "occluded" in reference:
        common, ia, ib = np.intersect1d(result["occluded_index"], reference["occluded_index"], return_indices=True)
        if len(common):
            out["occluded_same"] = float(np.mean(result["occluded"][ia] == reference["occluded"][ib]))
    return out


METRICS = ("build_seconds", "closest_mrays", "occluded_mrays", "incoherent_mrays", "rss_growth_bytes",
           "closest_mrays_per_cpu_second", "occluded_mrays_per_cpu_second", "incoherent_mrays_per_cpu_second")
LOWER_IS_BETTER = ("build_seconds", "rss_growth_bytes")


def summarise(runs):
    """Best (min time, max rate) and median of every metric over the repeats; the first run's info."""
    metas = [r["meta"] for r in runs if "meta" in r]
    if not metas:
        return {"error": next((r["error"] for r in runs if "error" in r), "no run")}
    return summarise_metas(metas)


def summarise_metas(metas):
    out = {"runs": len(metas), "info": metas[0].get("info", {}), "closest_rays": metas[0].get("closest_rays"),
           "occluded_rays": metas[0].get("occluded_rays"), "all_runs": metas}
    for m in metas:  # rays per second of this process's CPU time: with one thread, the work itself,
        for kind in ("closest", "occluded", "incoherent"):  # whatever else the shared machine was running
            if m.get(kind + "_cpu_seconds"):
                m[kind + "_mrays_per_cpu_second"] = m[kind + "_rays"] / m[kind + "_cpu_seconds"] / 1e6
    for key in METRICS:
        values = [m[key] for m in metas if m.get(key) is not None]
        if values:
            out[key] = min(values) if key in LOWER_IS_BETTER else max(values)
            out[key + "_median"] = float(np.median(values))
    return out


def resummarise(result):
    """Recomputes every summary of a JSON result from its "all_runs" (for --tables-from)."""
    for record in result["scenes"]:
        for peer, by_threads in record["peers"].items():
            for threads, summary in by_threads.items():
                if "all_runs" in summary:
                    agreement_ = summary.get("agreement_with_embreex")
                    by_threads[threads] = summarise_metas(summary["all_runs"])
                    if agreement_ is not None:
                        by_threads[threads]["agreement_with_embreex"] = agreement_
    return result


def run_scene(name, spec, args, blender, work_root):
    path, info = scene_file(args.cache, name, spec, args.camera_size, args.fresh)
    print("\n{}: {} triangles, {} primary rays ({:.0%} hit), {} shadow rays".format(
        name, info["triangles"], info["primary_rays"], info["hit_fraction"], info["shadow_rays"]), flush=True)
    peers = [p for p in args.peers if p in PY_PEERS and (p != "brute" or info["triangles"] <= BRUTE_MAX_TRIANGLES)]
    runs = {}  # (peer, threads) -> [result, ...]
    for repeat in range(args.repeat):
        for threads in args.threads:
            order = peers[repeat % len(peers):] + peers[:repeat % len(peers)]
            for peer in order:
                with tempfile.TemporaryDirectory(dir=work_root) as work:
                    runs.setdefault((peer, threads), []).extend(
                        run_python_peer(peer, path, info, threads, work, args).values())
        if blender and 1 in args.threads:
            with tempfile.TemporaryDirectory(dir=work_root) as work:
                for peer, result in run_blender(blender, path, work, args).items():
                    runs.setdefault((peer, 1), []).append(result)
        print("  repeat {} done".format(repeat + 1), flush=True)

    record = {"scene": name, **info, "peers": {}}
    for (peer, threads), results in runs.items():
        summary = summarise(results)
        reference = next((r for r in runs.get(("embreex", threads), runs.get(("embreex", 1), [])) if "meta" in r), None)
        first = next((r for r in results if "meta" in r), None)
        if reference is not None and first is not None and peer != "embreex":
            summary["agreement_with_embreex"] = agreement(first, reference)
        record["peers"].setdefault(peer, {})[str(threads)] = summary
    return record


# ----------------------------------------------------------------------------------------------
# Tables.

def get(record, peer, threads, key):
    value = record["peers"].get(peer, {}).get(str(threads), {}).get(key)
    return value


def ratio(record, peer_a, peer_b, key, threads=1, invert=False):
    a, b = get(record, peer_a, threads, key), get(record, peer_b, threads, key)
    if a is None or b is None or a == 0 or b == 0:
        return None
    return b / a if invert else a / b


def fmt(value, digits=2, suffix=""):
    if value is None:
        return "-"
    if abs(value) >= 100:
        return "{:,.0f}{}".format(value, suffix)
    return "{:.{}g}{}".format(value, max(digits, 1) + (1 if abs(value) >= 10 else 0), suffix)


def measurement_rows(records, threads_list):
    """One row per (scene, peer): build, closest, occlusion at each thread count, memory, agreement."""
    rows = []
    order = PY_PEERS + BLENDER_PEERS
    for r in records:
        for peer in [p for p in order if p in r["peers"]]:
            cells = {"scene": r["scene"], "triangles": r["triangles"], "peer": peer}
            for t in threads_list:
                s = r["peers"][peer].get(str(t), {})
                if "error" in s:
                    cells["error"] = s["error"]
                cells["build_{}".format(t)] = s.get("build_seconds")
                cells["closest_{}".format(t)] = s.get("closest_mrays")
                cells["occluded_{}".format(t)] = s.get("occluded_mrays")
                cells["incoherent_{}".format(t)] = s.get("incoherent_mrays")
            s1 = r["peers"][peer].get("1", r["peers"][peer].get(str(threads_list[0]), {}))
            cells["rss_mb"] = None if s1.get("rss_growth_bytes") is None else s1["rss_growth_bytes"] / 2**20
            cells["rays"] = s1.get("closest_rays")
            a = s1.get("agreement_with_embreex", {})
            cells.update({"hit_miss": a.get("hit_miss"), "same_triangle": a.get("same_triangle"),
                          "t_error_max": a.get("t_error_max"), "t_error_mean": a.get("t_error_mean"),
                          "occluded_same": a.get("occluded_same")})
            rows.append(cells)
    return rows


def pct(x):
    return "-" if x is None else "{:.3f} %".format(100 * x) if x < 0.9995 and x > 0 else "{:.2f} %".format(100 * x)


def markdown_tables(records, threads_list, targets, info):
    loads = [info.get("load_average_at_start") or [0], info.get("load_average_at_end") or [0]]
    lines = ["Measured {} on {} ({} CPUs), load average {:.1f} at the start and {:.1f} at the end; best of {} "
             "processes per measurement. Mrays/s at {} thread(s).".format(
                 info["date"], info["cpu_model"], info["cpus"], loads[0][0], loads[1][0], info["repeat"],
                 " / ".join(map(str, threads_list))), ""]
    tl = " / ".join("{} thr".format(t) for t in threads_list)
    lines.append("| scene | triangles | peer | build (s), {0} | closest hit, {0} | occlusion, {0} | incoherent, {0} "
                 "| RSS growth (MB) | rays | hit/miss = Embree | same triangle | max / mean abs t error "
                 "| occluded = Embree |".format(tl))
    lines.append("|" + "---|" * 13)
    for row in measurement_rows(records, threads_list):
        joined = lambda key: " / ".join(fmt(row.get("{}_{}".format(key, t)), 3) for t in threads_list)  # noqa: E731
        terr = "-" if row["t_error_max"] is None else "{:.1e} / {:.1e}".format(row["t_error_max"], row["t_error_mean"])
        lines.append("| {} | {:,} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |".format(
            row["scene"], row["triangles"],
            row["peer"] + (" (error: {})".format(row["error"]) if "error" in row else ""),
            joined("build"), joined("closest"), joined("occluded"), joined("incoherent"), fmt(row["rss_mb"], 3),
            fmt(row["rays"]),
            pct(row["hit_miss"]), pct(row["same_triangle"]), terr, pct(row["occluded_same"])))
    lines += ["", "kdcast / peer, single thread, from one run (throughput ratios: above 1 kdcast is faster; "
              "build: kdcast's time over the peer's, below 1 kdcast builds faster). In brackets: the same from "
              "each process's CPU time, which on a shared machine leaves out the time other jobs took:", ""]
    lines.append("| scene | triangles | " + " | ".join(title for title, *_ in RATIOS) + " |")
    lines.append("|" + "---|" * (2 + len(RATIOS)))
    for r in records:
        cells = []
        for title, a, b, key, cpu_key in RATIOS:
            wall, cpu = ratio(r, a, b, key), (ratio(r, a, b, cpu_key) if cpu_key else None)
            cpu_text = "" if cpu is None else " ({}x)".format(fmt(cpu, 2))
            cells.append("-" if wall is None else "{}x{}".format(fmt(wall, 2), cpu_text))
        lines.append("| {} | {:,} | {} |".format(r["scene"], r["triangles"], " | ".join(cells)))
    lines += ["", "| target (1 thread, primary rays {0}x{0}) | limit | measured (wall clock) | from CPU time | |"
              .format(info["camera_size"]), "|---|---|---|---|---|"]
    for t in targets:
        verdict = {True: "met", False: "**missed**", None: "not measured"}[t["met"]]
        lines.append("| {} | {} | {} | {} | {} |".format(t["description"], t["limit"], t["measured"], t["measured_cpu"],
                                                         verdict))
    return "\n".join(lines) + "\n"


# (column title, peer a, peer b, metric, the same metric from CPU time): a's value over b's.
RATIOS = (
    ("closest / Embree", "kdcast", "embreex", "closest_mrays", "closest_mrays_per_cpu_second"),
    ("occlusion / Embree", "kdcast", "embreex", "occluded_mrays", "occluded_mrays_per_cpu_second"),
    ("incoherent / Embree", "kdcast", "embreex", "incoherent_mrays", "incoherent_mrays_per_cpu_second"),
    ("build time / Embree", "kdcast", "embreex", "build_seconds", None),
    ("closest / Open3D", "kdcast", "open3d", "closest_mrays", "closest_mrays_per_cpu_second"),
    ("occlusion / Open3D", "kdcast", "open3d", "occluded_mrays", "occluded_mrays_per_cpu_second"),
    ("incoherent / Open3D", "kdcast", "open3d", "incoherent_mrays", "incoherent_mrays_per_cpu_second"),
    ("closest / mathutils loop (in Blender)", "kdcast_blender", "mathutils", "closest_mrays",
     "closest_mrays_per_cpu_second"),
    ("closest / scene.ray_cast (in Blender)", "kdcast_blender", "scene_ray_cast", "closest_mrays",
     "closest_mrays_per_cpu_second"),
    ("closest / BruteForce", "kdcast", "brute", "closest_mrays", "closest_mrays_per_cpu_second"),
)
# The targets: key -> (description, the RATIOS column it reads, which scenes, limit,
# whether the ratio must stay below the limit rather than reach it).
TARGETS = {
    "closest_vs_embreex": ("closest hit >= 0.5x Embree single-ray, every scene", "closest / Embree", "all", 0.5, False),
    "occluded_vs_embreex": ("occlusion >= 0.5x Embree single-ray, every scene", "occlusion / Embree", "all", 0.5,
                            False),
    # Issue 17: every ray kind, 1 thread.
    "camera_vs_embreex": ("camera rays (closest hit) >= 1.0x Embree single-ray, every scene", "closest / Embree",
                          "all", 1.0, False),
    "shadow_vs_embreex": ("shadow rays (any hit) >= 0.9x Embree single-ray, every scene", "occlusion / Embree",
                          "all", 0.9, False),
    "incoherent_vs_embreex": ("incoherent rays (closest hit) >= 0.8x Embree single-ray, every scene",
                              "incoherent / Embree", "all", 0.8, False),
    "closest_vs_mathutils": (">= 5x mathutils.bvhtree Python loop (same Blender process)",
                             "closest / mathutils loop (in Blender)", "all", 5.0, False),
    "build_vs_embreex_1m": ("build <= 20x Embree's build at ~1M triangles (kdcast/Embree time)",
                            "build time / Embree", "goal-1M", 20.0, True),
}


def check_targets(records):
    out = []
    ratios = {title: (a, b, key, cpu_key) for title, a, b, key, cpu_key in RATIOS}
    for key, (description, title, scenes, limit, below) in TARGETS.items():
        a, b, metric, cpu_metric = ratios[title]
        chosen = [r for r in records if scenes == "all" or r["scene"] == scenes]
        entry = {"target": key, "description": description, "limit": ("<= {}x" if below else ">= {}x").format(limit),
                 "measured": "-", "measured_cpu": "-", "met": None, "per_scene": {}, "per_scene_cpu": {}}
        for suffix, m in (("", metric), ("_cpu", cpu_metric)):
            values = {r["scene"]: ratio(r, a, b, m) for r in chosen} if m else {}
            values = {k: v for k, v in values.items() if v is not None}
            entry["per_scene" + suffix] = values
            if values:
                worst_scene = (max if below else min)(values, key=values.get)
                worst = values[worst_scene]
                which = ("worst: " if len(values) > 1 else "") + worst_scene
                entry["measured" + suffix] = "{}x ({})".format(fmt(worst, 2), which)
                if not suffix:
                    entry["met"] = worst <= limit if below else worst >= limit
        out.append(entry)
    return out


def print_table(records, threads_list, targets, info):
    print("\n# kdcast and its peers: {} ({} CPUs), {}, load average {} -> {}".format(
        info["cpu_model"], info["cpus"], info["date"], info.get("load_average_at_start"),
        info.get("load_average_at_end")))
    tl = "/".join(map(str, threads_list))
    head = ("{:14s} {:>9s} {:15s} {:>15s} {:>17s} {:>17s} {:>17s} {:>8s} {:>7s} {:>9s} {:>9s} {:>9s} {:>9s}".format(
        "scene", "tris", "peer", "build s " + tl, "closest Mr/s " + tl, "occl Mr/s " + tl, "incoh Mr/s " + tl,
        "RSS MB", "rays", "hit/miss", "same tri", "max dt", "occl="))
    print(head)
    print("-" * len(head))
    for row in measurement_rows(records, threads_list):
        joined = lambda key: "/".join(fmt(row.get("{}_{}".format(key, t)), 3) for t in threads_list)  # noqa: E731
        print("{:14s} {:>9,d} {:15s} {:>15s} {:>17s} {:>17s} {:>17s} {:>8s} {:>7s} {:>9s} {:>9s} {:>9s} {:>9s}{}".format(
            row["scene"], row["triangles"], row["peer"], joined("build"), joined("closest"), joined("occluded"),
            joined("incoherent"),
            fmt(row["rss_mb"], 3), fmt(row["rays"]), pct(row["hit_miss"]), pct(row["same_triangle"]),
            "-" if row["t_error_max"] is None else "{:.1e}".format(row["t_error_max"]), pct(row["occluded_same"]),
            "  error: " + row["error"] if "error" in row else ""))
    print("\ntargets (kdcast / peer, 1 thread):")
    for t in targets:
        print("  {:66s} {:>8s}  measured {:26s} from CPU time {:26s} {}".format(
            t["description"], t["limit"], t["measured"], t["measured_cpu"],
            {True: "met", False: "MISSED", None: "-"}[t["met"]]))


def peer_versions():
    """Which peers import in this Python, with their versions (or why not)."""
    out = {}
    for name in ("embreex", "open3d"):
        code = "import {0}; print({0}.__version__)".format(name)
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        out[name] = proc.stdout.strip() if proc.returncode == 0 else "unavailable: " + (
            proc.stderr.strip().splitlines() or ["?"])[-1]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/bench_peers.json", help="JSON output (default %(default)s); "
                        "the Markdown goes next to it with .md")
    parser.add_argument("--scenes", default="", help="comma-separated scene names (default: all; see --list)")
    parser.add_argument("--list", action="store_true", help="print the scene names and exit")
    parser.add_argument("--peers", default=",".join(PY_PEERS), help="Python peers (default %(default)s)")
    parser.add_argument("--threads", default="1,2", help="thread counts (default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="processes per measurement (default %(default)s)")
    parser.add_argument("--inner", type=int, default=3, help="query runs per process, best kept (default %(default)s)")
    parser.add_argument("--camera-size", type=int, default=512, help="primary rays: N x N (default %(default)s)")
    parser.add_argument("--cache", default="out/bench_peers_cache", help="scene .npz cache (default %(default)s)")
    parser.add_argument("--fresh", action="store_true", help="rewrite the cached scene files")
    parser.add_argument("--timeout", type=int, default=900, help="seconds per child process (default %(default)s)")
    parser.add_argument("--no-blender", action="store_true", help="skip the Blender peers even if blender is on PATH")
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: goal-1k, goal-10k, stadium-10k, horse; 128x128 rays; 1 repeat")
    parser.add_argument("--tables-from", metavar="JSON", help="measure nothing: print and write the tables (and "
                        "--out) again from an earlier run's JSON, its summaries recomputed from every run it kept")
    args = parser.parse_args(argv)
    if args.tables_from:
        with open(args.tables_from) as f:
            result = resummarise(json.load(f))
        result["targets"] = check_targets(result["scenes"])
        return report(result, args.out)
    names = [s for s in args.scenes.split(",") if s]
    if args.quick:
        args.camera_size, args.repeat = min(args.camera_size, 128), 1
        names = names or ["goal-1k", "goal-10k", "stadium-10k", "horse"]
    specs = scene_specs(names, args.quick)
    if args.list:
        print("\n".join(specs))
        return
    args.peers = [p for p in args.peers.split(",") if p]
    args.threads = [int(t) for t in args.threads.split(",") if t]
    if max(args.threads) > len(os.sched_getaffinity(0)):
        raise SystemExit("bench_peers: only {} CPUs available".format(len(os.sched_getaffinity(0))))
    blender = None if args.no_blender else shutil.which(os.environ.get("BLENDER", "blender"))

    info = bench_core.machine_info()
    info.update({"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                 "repeat": args.repeat, "inner": args.inner, "camera_size": args.camera_size,
                 "peers": peer_versions(), "blender": blender,
                 "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")})
    print("kdcast {} vs {} on {} ({} CPUs), {}; blender: {}".format(
        info["kdcast"], info["peers"], info["cpu_model"], info["cpus"], info["date"], blender or "not found"))
    os.makedirs(args.cache, exist_ok=True)
    work_root = tempfile.mkdtemp(prefix="bench_peers_")
    try:
        records = [run_scene(name, spec, args, blender, work_root) for name, spec in specs.items()]
    finally:
        shutil.rmtree(work_root, ignore_errors=True)
    info["load_average_at_end"] = list(os.getloadavg())
    report({"benchmark": "kdcast peers", "machine": info, "threads": args.threads, "scenes": records,
            "targets": check_targets(records)}, args.out)


def report(result, out):
    """Prints the table and writes the JSON to `out` and the Markdown next to it."""
    info, threads = result["machine"], result["threads"]
    print_table(result["scenes"], threads, result["targets"], info)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with open(out, "w") as f:
        json.dump(result, f, indent=2)
    md = os.path.splitext(out)[0] + ".md"
    with open(md, "w") as f:
        f.write(markdown_tables(result["scenes"], threads, result["targets"], info))
    print("\nwrote {} and {}".format(out, md))


if __name__ == "__main__":
    main()
