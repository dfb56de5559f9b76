"""Trace speed by ray kind: kdcast, Embree and Open3D on the same camera, shadow and incoherent
rays, in one process, taking turns.

    bash bench/setup_bench.sh                                   # once: .venv-bench with the peers
    OPENBLAS_NUM_THREADS=1 .venv-bench/bin/python bench/bench_trace.py [--scenes bunny,goal-100k]
        [--rounds 5] [--threads 1,2] [--camera-size 512] [--out out/bench_trace.json]

The rays (bench/ray_kinds.py): 512 x 512 camera rays (closest hit), one shadow ray per camera hit
to a point light (any hit), one cosine-weighted incoherent ray per camera hit around the geometric
normal with t_max = 1/4 of the scene diagonal (closest hit).

Protocol: every structure is built once; then for each of --rounds rounds every (kind, threads)
query runs once per peer, the peers in turn (the order rotates between rounds), so a slow spell
of a shared machine hits all of them alike. Reported: best and median Mrays/s over the rounds,
and the spread (worst / best) as the noise of the run; at one thread also the best rate per second
of the process's CPU time, which leaves out the time other jobs of a shared machine took. Embree runs through embreex (one
rtcIntersect1 / rtcOccluded1 per ray, robust scene flag; always one thread), Open3D's
RaycastingScene batched with nthreads. Agreement with Embree (hit/miss, same triangle, occluded)
is printed too. Prints a table, writes JSON and a Markdown table next to it. Nothing here asserts.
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
import bench_core  # noqa: E402  (GOAL and stadium scenes, machine_info)
import ray_kinds  # noqa: E402
import real_meshes  # noqa: E402
from bench_core import geometry, kdcast  # noqa: E402

DEFAULT_SCENES = "bunny,asteroid,cat,horse,goal-100k,stadium-100k,goal-1M"


def scene_mesh_and_camera(name):
    """(vertices, triangles, eye, target, up) of a scene name."""
    if name in real_meshes.REAL_MESHES:
        import bench_peers  # noqa: E402  (its camera framing of the scans)
        mesh = real_meshes.load_real_mesh(name)
        view, up = bench_peers.REAL_VIEWS.get(name, ((0.3, 0.35, 1.0), (0.0, 1.0, 0.0)))
        eye, target = bench_peers.frame_mesh(mesh, view, up)
        return mesh[0], mesh[1], eye, target, up
    for scene, make, (eye, target) in bench_core.scenes([1000, 10_000, 100_000, 1_000_000], False):
        if scene == name:
            mesh = make()
            return mesh[0], mesh[1], eye, target, (0.0, 0.0, 1.0)
    if name.startswith("stadium-"):
        n = int(float(name.split("-")[1].rstrip("kM")) * (1000 if name.endswith("k") else 10**6))
        mesh = geometry.teapot_in_stadium(n)
        return mesh[0], mesh[1], (0.0, -6.0, 3.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)
    raise SystemExit("bench_trace: unknown scene {}".format(name))


# Each peer: build(vertices, triangles) -> structure; query(structure, kind, o, d, t_max, threads)
# -> (triangle or occluded array); threads it can use (None: any).

def kdcast_peer():
    def build(v, tri):
        return kdcast.KdTree(v, tri, threads=1)

    def query(tree, kind, o, d, t_max, threads):
        if kind == "shadow":
            return np.asarray(tree.occluded(o, d, t_max, threads=threads))
        return np.asarray(tree.intersect(o, d, t_max=t_max, threads=threads).triangle)
    return build, query, None


def embreex_peer():
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    def build(v, tri):
        s = rtcore_scene.EmbreeScene(robust=True)
        TriangleMesh(s, v, tri)
        s.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # rtcCommitScene happens here
        return s

    def query(s, kind, o, d, t_max, threads):
        dists = None if np.isinf(t_max) else np.full(len(o), t_max, dtype=np.float32)
        if kind == "shadow":
            return s.run(o, d, dists=dists, query="OCCLUDED") >= 0
        return s.run(o, d, dists=dists, output=1)["primID"].astype(np.int64)
    return build, query, (1,)


def open3d_peer():
    import open3d as o3d

    def build(v, tri):
        s = o3d.t.geometry.RaycastingScene(nthreads=1)
        s.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(tri.astype(np.uint32)))
        s.cast_rays(o3d.core.Tensor(np.array([[0, 0, 0, 1, 1, 1]], np.float32)), nthreads=1)
        return s

    # Packing the rays into Open3D's (N, 6) tensor is part of calling it, so it is timed.
    def query(s, kind, o, d, t_max, threads):
        rays = o3d.core.Tensor(np.ascontiguousarray(np.hstack([o, d]), dtype=np.float32))
        if kind == "shadow":
            return s.test_occlusions(rays, tnear=0.0, tfar=t_max, nthreads=threads).numpy().astype(bool)
        out = s.cast_rays(rays, nthreads=threads)
        ids = out["primitive_ids"].numpy().astype(np.int64)
        t = out["t_hit"].numpy()
        return np.where((ids != 0xFFFFFFFF) & (t <= t_max), ids, -1)
    return build, query, None


PEERS = {"kdcast": kdcast_peer, "embreex": embreex_peer, "open3d": open3d_peer}


def run_scene(name, args):
    v, tri, eye, target, up = scene_mesh_and_camera(name)
    v = np.ascontiguousarray(v, dtype=np.float32)
    tri = np.ascontiguousarray(tri, dtype=np.int32)
    origins, directions = geometry.camera_rays(eye, target, args.camera_size, args.camera_size, up=up)
    rays, hit_fraction = ray_kinds.make_rays(kdcast, v, tri, origins, directions, ray_kinds.light_for(eye, target, up))
    print("\n{}: {:,} triangles, {:,} camera rays ({:.0%} hit), {:,} shadow and incoherent rays".format(
        name, len(tri), len(origins), hit_fraction, len(rays["shadow"][0])), flush=True)
    peers, structures, record = {}, {}, {"scene": name, "triangles": int(len(tri)), "hit_fraction": hit_fraction,
                                         "rays": {k: int(len(r[0])) for k, r in rays.items()}, "peers": {}}
    for peer in args.peers:
        try:
            build, query, threads = PEERS[peer]()
        except ImportError as exc:
            print("  {} unavailable: {}".format(peer, exc))
            continue
        t0 = time.perf_counter()
        structures[peer] = build(v, tri)
        record["peers"][peer] = {"build_seconds": time.perf_counter() - t0, "runs": {}}
        peers[peer] = (query, threads)
    if "kdcast" in structures:
        record["peers"]["kdcast"]["stats"] = dict(structures["kdcast"].stats)
    answers = {}
    for rnd in range(args.rounds):
        order = list(peers)[rnd % len(peers):] + list(peers)[:rnd % len(peers)]
        for kind in ray_kinds.KINDS:
            o, d, t_max = rays[kind]
            for threads in args.threads:
                for peer in order:
                    query, allowed = peers[peer]
                    if allowed is not None and threads not in allowed:
                        continue
                    c0, t0 = time.process_time(), time.perf_counter()
                    answer = query(structures[peer], kind, o, d, t_max, threads)
                    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
                    key = "{}/{}".format(kind, threads)
                    record["peers"][peer]["runs"].setdefault(key, []).append(len(o) / seconds / 1e6)
                    if threads == 1:  # one thread: the CPU time is the work, whatever else the machine runs
                        record["peers"][peer].setdefault("cpu_runs", {}).setdefault(key, []).append(
                            len(o) / max(cpu, 1e-9) / 1e6)
                    answers.setdefault((peer, kind), answer)
        print("  round {} done".format(rnd + 1), flush=True)
    for peer, entry in record["peers"].items():
        entry["best"] = {key: max(r) for key, r in entry["runs"].items()}
        entry["median"] = {key: statistics.median(r) for key, r in entry["runs"].items()}
        entry["spread"] = {key: min(r) / max(r) for key, r in entry["runs"].items()}
        entry["best_per_cpu_second"] = {key: max(r) for key, r in entry.get("cpu_runs", {}).items()}
        if peer != "embreex" and ("embreex", "camera") in answers:
            agree = {}
            for kind in ray_kinds.KINDS:
                a, b = answers[(peer, kind)], answers[("embreex", kind)]
                if kind == "shadow":
                    agree[kind] = {"occluded_same": float(np.mean(a == b))}
                else:
                    both = (a >= 0) & (b >= 0)
                    agree[kind] = {"hit_miss": float(np.mean((a >= 0) == (b >= 0))),
                                   "same_triangle": float(np.mean(a[both] == b[both])) if both.any() else None}
            entry["agreement_with_embreex"] = agree
    return record


def ratio(record, key, stat="best"):
    """kdcast's `stat` Mrays/s for `key` ("kind/threads") over Embree's single-thread one."""
    a = record["peers"].get("kdcast", {}).get(stat, {}).get(key)
    b = record["peers"].get("embreex", {}).get(stat, {}).get(key.split("/")[0] + "/1")
    return None if not a or not b else a / b


def table(records, threads, info):
    lines = ["Measured {} on {} ({} CPUs), kdcast SIMD level {}, load average {:.1f} at the start; one process, "
             "the peers taking turns, best (median) of {} rounds, Mrays/s. Embree: embreex's single-ray loop, "
             "one thread; kdcast and Open3D at {} thread(s).".format(
                 info["date"], info["cpu_model"], info["cpus"], info["simd_level"],
                 (info.get("load_average_at_start") or [0])[0], info["rounds"], " / ".join(map(str, threads))), ""]
    lines.append("| scene | triangles | ray kind | kdcast, {} | Embree, 1 thr | Open3D, {} | kdcast / Embree, 1 thr "
                 "(medians) | the same from CPU time | run's spread (worst/best round, kdcast / Embree) |".format(
                     " / ".join("{} thr".format(t) for t in threads), " / ".join("{} thr".format(t) for t in threads)))
    lines.append("|" + "---|" * 9)
    for r in records:
        for kind in ray_kinds.KINDS:
            def cell(peer, ts):
                p = r["peers"].get(peer)
                if not p:
                    return "-"
                vals = ["{:.2f} ({:.2f})".format(p["best"][k], p["median"][k]) for k in
                        ("{}/{}".format(kind, t) for t in ts) if k in p["best"]]
                return " / ".join(vals) or "-"
            rb, rm = ratio(r, kind + "/1"), ratio(r, kind + "/1", "median")
            rc = ratio(r, kind + "/1", "best_per_cpu_second")
            spread = " / ".join("{:.2f}".format(r["peers"][p]["spread"][kind + "/1"]) for p in ("kdcast", "embreex")
                                if p in r["peers"])
            lines.append("| {} | {:,} | {} | {} | {} | {} | {} | {} | {} |".format(
                r["scene"], r["triangles"], kind, cell("kdcast", threads), cell("embreex", (1,)),
                cell("open3d", threads), "-" if rb is None else "{:.2f}x ({:.2f}x)".format(rb, rm),
                "-" if rc is None else "{:.2f}x".format(rc), spread))
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", default=DEFAULT_SCENES, help="comma-separated (default %(default)s)")
    parser.add_argument("--peers", default="kdcast,embreex,open3d")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--camera-size", type=int, default=512)
    parser.add_argument("--out", default="out/bench_trace.json")
    args = parser.parse_args(argv)
    args.peers = [p for p in args.peers.split(",") if p]
    args.threads = [int(t) for t in args.threads.split(",") if t]
    info = bench_core.machine_info()
    info.update({"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                 "rounds": args.rounds, "camera_size": args.camera_size,
                 "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")})
    print("kdcast {} ({}) on {} ({} CPUs), {}".format(info["kdcast"], info["simd_level"], info["cpu_model"],
                                                        info["cpus"], info["date"]), flush=True)
    records = [run_scene(name, args) for name in args.scenes.split(",") if name]
    info["load_average_at_end"] = list(os.getloadavg())
    md = table(records, args.threads, info)
    print("\n" + md)
    for r in records:
        a = r["peers"].get("kdcast", {}).get("agreement_with_embreex")
        if a:
            print("  {} agreement with Embree: {}".format(r["scene"], json.dumps(a)))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"benchmark": "kdcast trace speed by ray kind", "machine": info, "threads": args.threads,
                   "scenes": records}, f, indent=2)
    with open(os.path.splitext(args.out)[0] + ".md", "w") as f:
        f.write(md)
    print("wrote {} and its .md".format(args.out))


if __name__ == "__main__":
    main()
