"""One measurement of one ray caster on one scene, in a process of its own (bench_peers.py's child).

    python bench/peer_runners.py PEER SCENE.npz RESULT.npz --threads N [--inner K]

PEER is kdcast, brute (kdcast.BruteForce), embreex or open3d. The child loads the scene file the
driver wrote (vertices, triangles, primary, shadow and incoherent rays), builds the peer's
structure (timed, with the RSS growth it caused), runs the closest-hit query on the primary rays,
the occlusion query on the shadow rays and the closest-hit query up to t_max on the incoherent
rays, each the best of K runs, and writes the timings and the per-ray answers
(triangle, t, occluded) to RESULT.npz for the driver's agreement check.

The thread count is the driver's job as well as ours: it pins this process to N CPUs before it
starts (so TBB, which Embree and Open3D use, sees N), and here the peers that take a thread count
get N (kdcast threads=, Open3D nthreads=). embreex's `run` is a single-ray loop that holds the
GIL: its queries always use one thread, only its build can use N.

bench_mathutils.py (inside Blender) writes the same RESULT format, through write_result below.
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_util import best_time, rss_bytes  # noqa: E402

# Peers that can only answer a subset of the rays in reasonable time take an evenly strided
# subset: `ray_subset(n, budget)` rays, and say which with the "ray_index" array.


def ray_subset(n, budget):
    """Indices of about `budget` rays spread evenly over all n (all of them when budget >= n)."""
    if budget is None or budget >= n:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max(1, int(budget))).astype(np.int64))


def load_scene(path):
    with np.load(path) as f:
        return {key: f[key] for key in f.files}


def write_result(path, meta, closest_index, triangle, t, occluded_index, occluded):
    """The child's answer: `meta` (JSON-able timings), the closest-hit triangle (-1 on a miss) and
    t (inf on a miss) for the primary rays at closest_index, occluded for the shadow rays at
    occluded_index (None where the peer has no occlusion query)."""
    arrays = {"meta": np.array(json.dumps(meta)),
              "closest_index": np.asarray(closest_index, dtype=np.int64),
              "triangle": np.asarray(triangle, dtype=np.int64),
              "t": np.asarray(t, dtype=np.float64)}
    if occluded is not None:
        arrays["occluded_index"] = np.asarray(occluded_index, dtype=np.int64)
        arrays["occluded"] = np.asarray(occluded, dtype=bool)
    np.savez(path, **arrays)


def measure(build, closest, occluded, scene, inner, closest_budget=None, occluded_budget=None, prepare=None,
            within=None):
    """Times build() (its result is the structure), then closest(structure, *rays) -> (triangle, t)
    on the primary rays, occluded(structure, *rays, t_max) -> bool on the shadow rays and, where
    given, within(structure, *rays, t_max) -> (triangle, t) (closest hit up to t_max) on the
    incoherent rays, where rays = prepare(origins, directions), made before the clock starts
    (default: the two arrays); returns what write_result takes."""
    prepare = prepare or (lambda o, d: (o, d))
    rss0 = rss_bytes()
    build_s, build_cpu, structure = best_time(build, 1)
    rss1 = rss_bytes()
    o, d = scene["origins"], scene["directions"]
    ci = ray_subset(len(o), closest_budget)
    rays = prepare(np.ascontiguousarray(o[ci]), np.ascontiguousarray(d[ci]))
    closest_s, closest_cpu, (triangle, t) = best_time(lambda: closest(structure, *rays), inner)
    meta = {"build_seconds": build_s, "build_cpu_seconds": build_cpu,
            "rss_growth_bytes": None if rss0 is None else rss1 - rss0,
            "closest_rays": len(ci), "closest_seconds": closest_s, "closest_cpu_seconds": closest_cpu,
            "closest_mrays": len(ci) / closest_s / 1e6}
    oi, occ = None, None
    if occluded is not None:
        so, sd, t_max = scene["shadow_origins"], scene["shadow_directions"], float(scene["shadow_t_max"])
        oi = ray_subset(len(so), occluded_budget)
        rays = prepare(np.ascontiguousarray(so[oi]), np.ascontiguousarray(sd[oi]))
        occ_s, occ_cpu, occ = best_time(lambda: occluded(structure, *rays, t_max), inner)
        meta.update({"occluded_rays": len(oi), "occluded_seconds": occ_s, "occluded_cpu_seconds": occ_cpu,
                     "occluded_mrays": len(oi) / occ_s / 1e6})
    if within is not None and "incoherent_origins" in scene:
        io, idir = scene["incoherent_origins"], scene["incoherent_directions"]
        ii = ray_subset(len(io), closest_budget)
        rays = prepare(np.ascontiguousarray(io[ii]), np.ascontiguousarray(idir[ii]))
        t_max = float(scene["incoherent_t_max"])
        inc_s, inc_cpu, _ = best_time(lambda: within(structure, *rays, t_max), inner)
        meta.update({"incoherent_rays": len(ii), "incoherent_seconds": inc_s, "incoherent_cpu_seconds": inc_cpu,
                     "incoherent_mrays": len(ii) / inc_s / 1e6})
    return meta, ci, triangle, t, oi, occ


# ----------------------------------------------------------------------------------------------
# The peers. Each is (build, closest, occluded, info) for the scene's arrays and a thread count;
# builds include whatever the peer defers to its first query (Embree commits the scene lazily).

def kdcast_peer(scene, threads, brute=False):
    import kdcast
    v, tri = scene["vertices"], scene["triangles"]

    def build():
        return kdcast.BruteForce(v, tri) if brute else kdcast.KdTree(v, tri, threads=threads)

    def closest(tree, o, d):
        hits = tree.intersect(o, d, threads=threads)
        return np.asarray(hits.triangle), np.asarray(hits.t)

    def occluded(tree, o, d, t_max):
        return np.asarray(tree.occluded(o, d, t_max, threads=threads))

    def within(tree, o, d, t_max):
        hits = tree.intersect(o, d, t_max=t_max, threads=threads)
        return np.asarray(hits.triangle), np.asarray(hits.t)

    info = {"version": getattr(kdcast, "__version__", "?"), "intersector": "watertight",
            "query_threads": threads}
    return build, closest, occluded, within, info


def embreex_peer(scene, threads):
    import embreex
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh
    v, tri = scene["vertices"], scene["triangles"]

    def build():
        s = rtcore_scene.EmbreeScene(robust=True)
        TriangleMesh(s, v, tri)
        s.run(scene["origins"][:1], scene["directions"][:1])  # rtcCommitScene happens here
        return s

    def closest(s, o, d):
        out = s.run(o, d, output=1)
        triangle = out["primID"].astype(np.int64)
        t = np.where(triangle >= 0, out["tfar"].astype(np.float64), np.inf)
        return triangle, t

    def occluded(s, o, d, t_max):
        return s.run(o, d, dists=t_max, query="OCCLUDED") >= 0  # geomID 0 when blocked, -1 if not

    def within(s, o, d, t_max):
        out = s.run(o, d, dists=np.full(len(o), t_max, dtype=np.float32), output=1)
        triangle = out["primID"].astype(np.int64)
        return triangle, np.where(triangle >= 0, out["tfar"].astype(np.float64), np.inf)

    info = {"version": embreex.__version__, "scene_flags": "robust", "query": "rtcIntersect1/rtcOccluded1 loop",
            "query_threads": 1, "build_threads": threads}
    return build, closest, occluded, within, info


def open3d_peer(scene, threads):
    import open3d as o3d
    v, tri = scene["vertices"], scene["triangles"]
    to_rays = lambda o, d: o3d.core.Tensor(np.ascontiguousarray(np.hstack([o, d]), dtype=np.float32))  # noqa: E731
    first = to_rays(scene["origins"][:1], scene["directions"][:1])

    def build():
        s = o3d.t.geometry.RaycastingScene(nthreads=threads)
        s.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(tri.astype(np.uint32)))
        s.cast_rays(first, nthreads=threads)  # the Embree scene is committed on the first query
        return s

    # Packing the rays into Open3D's (N, 6) tensor is part of calling it, so it is timed.
    def closest(s, o, d):
        out = s.cast_rays(to_rays(o, d), nthreads=threads)
        ids = out["primitive_ids"].numpy().astype(np.int64)
        hit = ids != 0xFFFFFFFF
        return np.where(hit, ids, -1), np.where(hit, out["t_hit"].numpy().astype(np.float64), np.inf)

    def occluded(s, o, d, t_max):
        return s.test_occlusions(to_rays(o, d), tnear=0.0, tfar=t_max, nthreads=threads).numpy().astype(bool)

    # cast_rays has no t_max: hits beyond it are dropped afterwards (timed with the query).
    def within(s, o, d, t_max):
        triangle, t = closest(s, o, d)
        beyond = t > t_max
        return np.where(beyond, -1, triangle), np.where(beyond, np.inf, t)

    info = {"version": o3d.__version__, "query_threads": threads, "build_threads": threads}
    return build, closest, occluded, within, info


PEERS = {"kdcast": kdcast_peer, "brute": lambda scene, threads: kdcast_peer(scene, threads, brute=True),
         "embreex": embreex_peer, "open3d": open3d_peer}


def main(argv=None):
    import argparse
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("peer", choices=sorted(PEERS))
    parser.add_argument("scene")
    parser.add_argument("result")
    parser.add_argument("--threads", type=int, required=True)
    parser.add_argument("--inner", type=int, default=3, help="query runs in this process, best kept")
    parser.add_argument("--ray-budget", type=int, default=None,
                        help="answer only this many (evenly spread) rays of each kind")
    args = parser.parse_args(argv)
    scene = load_scene(args.scene)
    build, closest, occluded, within, info = PEERS[args.peer](scene, args.threads)
    meta, ci, triangle, t, oi, occ = measure(build, closest, occluded, scene, args.inner,
                                             args.ray_budget, args.ray_budget, within=within)
    meta.update({"peer": args.peer, "threads": args.threads, "info": info,
                 "cpus_allowed": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None})
    write_result(args.result, meta, ci, triangle, t, oi, occ)


if __name__ == "__main__":
    main()
