"""Speed versus accuracy: sweeps kdcast's build, intersection, rendering and shadow-offset knobs,
each alone and as the Draft / Balanced / Exact presets, and measures what each costs and gains.

    .venv/bin/python bench/bench_tradeoff.py [--out out] [--quick] [--threads 1] [--repeat 3]

Scenes: GOAL-like scenes (tests/native/geometry.goal_scene: 10k and 100k triangles; --quick: 10k)
and the Stanford bunny (69,666 triangles, from Debian's glmark2-data; bench/real_meshes.py).

- build: K_T, K_I, lambda, max depth, clipping, leaf size -> build time, nodes, references,
  memory, SAH cost (as built, and re-evaluated with the default constants so trees compare), and
  the closest-hit speed of one frame of primary rays;
- intersection: watertight / fast / float64 -> Mrays/s, and against the float64 reference
  (kdcast's float64 test on the default tree, itself checked against the float64 linear list on a
  sample): hit/miss agreement, triangle agreement (strict, and counting a hit at the same t on a
  shared edge as agreeing) and leaks (the reference hits, the test misses) on rays aimed at the
  vertices and edge points of each scene (from its camera, where the surface is crossed rather
  than grazed, so every such ray must hit) and, from inside, of a closed icosphere and subdivided
  cube at scale 1 and at the robustness tests' extremes (scale 1e-4 ... 1e4, offsets up to 1e6);
- render: resolution scale 1, 1/2, 1/4 (nearest-pixel upscaled) x intersector x shading mode ->
  frame time and the error against the exact full-resolution render (max and mean absolute error,
  PSNR, fraction of pixels that differ by more than 1/255 in some channel);
- shadow offset: scaled vs fixed -> acne and leak counts on the robustness tests' floor and sphere
  (geometric truth, tests/native/test_extremes_scale.py) and the cost of each;
- presets: each preset end to end (its build, its test, its resolution) with the same metrics.

Writes OUT/tradeoff.json, OUT/tradeoff.csv (one row per measurement), OUT/tradeoff.md (tables)
and OUT/tradeoff_pareto.png (time against error). Timings are the best of --repeat runs on
--threads threads; on one thread (the default) they are process CPU seconds, so other jobs on a
shared machine disturb them less. This is a benchmark, not a test: nothing here asserts.
"""
from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "native"))
import geometry  # noqa: E402  (the scene generators the native tests use)
import test_extremes_scale as extremes  # noqa: E402  (floor + sphere with geometric shadow truth)
from test_render import look_at, perspective, reference_rays  # noqa: E402
from test_watertight import surface_targets  # noqa: E402

import kdcast  # noqa: E402

from bench_core import machine_info  # noqa: E402
import real_meshes  # noqa: E402

INTERSECTORS = ("watertight", "fast", "float64")
SHADING = {"simple": dict(shading="simple", shadows=False), "simple+shadows": dict(shading="simple", shadows=True),
           "brdf": dict(shading="brdf", shadows=False), "brdf+shadows": dict(shading="brdf", shadows=True)}
SCALES = (1.0, 0.5, 0.25)
EXTREMES = [(1.0, 0.0), (1e-4, 0.0), (1e-2, 10.0), (1.0, 1e4), (1e2, 1e6), (1e4, 1e6)]
DIFFER = 1.0 / 255.0  # a pixel "differs" when some channel moves by more than one 8-bit step

BUILD_CONFIGS = [
    ("default", {}),
    ("K_T=5", dict(traversal_cost=5.0)),
    ("K_T=40", dict(traversal_cost=40.0)),
    ("K_T=80", dict(traversal_cost=80.0)),
    ("K_I=10", dict(intersection_cost=10.0)),
    ("K_I=40", dict(intersection_cost=40.0)),
    ("lambda=1", dict(empty_bonus=1.0)),
    ("lambda=0.5", dict(empty_bonus=0.5)),
    ("max_depth=12", dict(max_depth=12)),
    ("max_depth=18", dict(max_depth=18)),
    ("no clip", dict(clip=False)),
    ("leaf_size=2", dict(leaf_size=2)),
    ("leaf_size=4", dict(leaf_size=4)),
    ("leaf_size=8", dict(leaf_size=8)),
    ("no clip, leaf_size=2", dict(clip=False, leaf_size=2)),
    ("no clip, K_T=40", dict(clip=False, traversal_cost=40.0)),
]


# ---------------------------------------------------------------------------------------------
# Scenes

class Scene:
    def __init__(self, name, mesh, eye, target, up, light):
        self.name, self.mesh = name, (np.asarray(mesh[0], np.float32), np.asarray(mesh[1], np.int32))
        self.eye, self.target, self.up, self.light = eye, target, up, np.asarray(light, np.float64)

    @property
    def triangles(self):
        return len(self.mesh[1])

    def view(self, width, height):
        """(view_inverse, projection_inverse) of the scene's camera for a width x height frame."""
        return look_at(self.eye, self.target, self.up), np.linalg.inv(perspective(0.9, width / height, 0.05, 100.0))


def scenes(quick):
    out = [Scene(f"goal-{n // 1000}k", geometry.goal_scene(n), (0.0, -9.5, 5.0), (0.0, 0.0, 0.6), (0.0, 0.0, 1.0),
                 (2.0, -3.0, 8.0)) for n in ((10000,) if quick else (10000, 100000))]
    try:
        bunny = real_meshes.load_real_mesh("bunny")
    except Exception as exc:  # no apt-get / dpkg-deb: say so and go on with the GOAL scenes
        print(f"bench_tradeoff: bunny unavailable ({exc}); GOAL scenes only", file=sys.stderr)
    else:
        out.append(Scene("bunny", bunny, (0.8, 0.9, 2.9), (0.0, -0.05, 0.0), (0.0, 1.0, 0.0), (1.5, 3.0, 2.5)))
    return out


# ---------------------------------------------------------------------------------------------
# Helpers

def sah_cost(tree, traversal=15.0, intersection=20.0):
    """The tree's SAH cost under fixed constants (the default ones), so trees built with other
    constants can be compared; equals stats['sah_cost'] for a tree built with these constants."""
    lower, upper, _ = tree.boxes()
    e = np.asarray(upper, np.float64) - np.asarray(lower, np.float64)
    area = 2.0 * (e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 2] * e[:, 0])
    p = area / area[0] if area[0] > 0 else np.ones_like(area)
    leaf = np.asarray(tree.leaf_mask())
    counts = np.array([0 if t is None else len(t) for t in tree.leaf_triangles()], np.float64)
    return float(traversal * p[~leaf].sum() + intersection * (p[leaf] * counts[leaf]).sum())


def primary_rays(scene, width, height):
    view_inverse, projection_inverse = scene.view(width, height)
    o, d = reference_rays(view_inverse, projection_inverse, width, height)
    return np.ascontiguousarray(o.reshape(-1, 3), np.float32), np.ascontiguousarray(d.reshape(-1, 3), np.float32)


def accuracy(hits, ref):
    """Agreement of a Hits with the reference Hits."""
    tri, rtri = np.asarray(hits.triangle), np.asarray(ref.triangle)
    t, rt = np.asarray(hits.t, np.float64), np.asarray(ref.t, np.float64)
    same_hit = (tri >= 0) == (rtri >= 0)
    same_tri = tri == rtri
    with np.errstate(invalid="ignore"):  # inf - inf on rays both miss
        tie = (tri >= 0) & (rtri >= 0) & ~same_tri & (np.abs(t - rt) <= 1e-6 * np.maximum(np.abs(rt), 1e-30))
    return dict(rays=int(len(tri)), hit_agreement=float(same_hit.mean()), triangle_agreement=float(same_tri.mean()),
                triangle_or_tie_agreement=float((same_hit & (same_tri | tie)).mean()),
                disagreeing_rays=int((~(same_hit & (same_tri | tie))).sum()),
                leaks=int(((rtri >= 0) & (tri < 0)).sum()), extra_hits=int(((rtri < 0) & (tri >= 0)).sum()))


def edge_rays(mesh, rng, limit, origin=None):
    """Rays aimed exactly at a mesh's vertices and edge points (at most `limit`, sampled), from
    `origin`, or from the mesh's centre (inside a closed convex mesh) when None."""
    targets = surface_targets(mesh)
    if len(targets) > limit:
        targets = targets[rng.choice(len(targets), limit, replace=False)]
    if origin is None:
        origin = np.asarray(mesh[0], np.float64).mean(axis=0)
    origin = np.broadcast_to(np.asarray(origin, np.float64), targets.shape)
    return origin.copy(), targets - origin


def crossing_edge_rays(mesh, eye, rng, limit, min_cosine=0.1):
    """Rays from `eye` aimed exactly at vertices and edge points where the surface is crossed, not
    grazed: every triangle around the point faces the eye with |cos| >= min_cosine on the same
    side, and an edge has two triangles. Such a ray must hit (there or in front): a miss is a leak."""
    v, f = np.asarray(mesh[0], np.float64), np.asarray(mesh[1], np.int64)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = np.linalg.norm(n, axis=1)
    f, n = f[area > 0], n[area > 0] / area[area > 0, None]
    eye = np.asarray(eye, np.float64)
    # Per vertex: the smallest and largest cosine of its triangles towards the eye.
    cos_f = np.einsum("fk,fk->f", n, eye - v[f].mean(axis=1))
    cos_f /= np.linalg.norm(eye - v[f].mean(axis=1), axis=1)
    lo, hi = np.full(len(v), np.inf), np.full(len(v), -np.inf)
    for k in range(3):
        np.minimum.at(lo, f[:, k], cos_f)
        np.maximum.at(hi, f[:, k], cos_f)
    vertex_ok = (lo >= min_cosine) | (hi <= -min_cosine)
    # Per edge with exactly two triangles: both on the same side, both steep enough.
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(f)), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, owner = e[order], owner[order]
    same = np.all(e[1:] == e[:-1], axis=1)
    first = np.flatnonzero(same)
    paired = np.ones(len(first), bool)
    paired[1:] &= first[1:] != first[:-1] + 1  # an edge with three or more triangles: not paired
    paired[:-1] &= first[:-1] + 1 != first[1:]
    first = first[paired]
    c0, c1 = cos_f[owner[first]], cos_f[owner[first + 1]]
    edge_ok = ((c0 >= min_cosine) & (c1 >= min_cosine)) | ((c0 <= -min_cosine) & (c1 <= -min_cosine))
    edges = e[first][edge_ok]
    targets = [v[vertex_ok]] + [v[edges[:, 0]] * (1 - s) + v[edges[:, 1]] * s for s in (0.5, 0.25, 0.8125)]
    targets = np.concatenate(targets)
    if len(targets) > limit:
        targets = targets[rng.choice(len(targets), limit, replace=False)]
    return np.broadcast_to(eye, targets.shape).copy(), targets - eye


def moved(vertices, origins, directions, scale, offset):
    shift = extremes.offset_vector(offset)
    return ((np.asarray(vertices, np.float64) * scale + shift).astype(np.float32),
            (np.asarray(origins, np.float64) * scale + shift).astype(np.float32),
            (np.asarray(directions, np.float64) * scale).astype(np.float32))


def image_error(image, exact):
    diff = np.abs(np.asarray(image, np.float64) - np.asarray(exact, np.float64))
    mse = float((diff ** 2).mean())
    return dict(max_abs_error=float(diff.max()), mean_abs_error=float(diff.mean()),
                psnr_db=float("inf") if mse == 0 else float(10.0 * math.log10(1.0 / mse)),
                pixels_differing=float((diff.max(axis=-1) > DIFFER).mean()))


def timed(fn, repeat, threads):
    """(seconds, result) of the fastest of `repeat` runs. On one thread the clock is the process's
    CPU time: the work itself, even while other jobs share the cores; otherwise wall time."""
    clock = time.process_time if threads == 1 else time.perf_counter
    best, result = float("inf"), None
    for _ in range(repeat):
        start = clock()
        result = fn()
        best = min(best, clock() - start)
    return best, result


def render(scene, ks, tree, width, height, threads, repeat, resolution_scale=1.0, **kwargs):
    """(seconds, upscaled image) of the best of `repeat` renders at resolution_scale (upscaling
    included in the time)."""
    w, h = kdcast.scaled_size(width, height, resolution_scale)
    view_inverse, projection_inverse = scene.view(w, h)
    return timed(lambda: kdcast.upscale(kdcast.render(ks, tree, view_inverse, projection_inverse, w, h, scene.light,
                                                      threads=threads, **kwargs)[0], width, height), repeat, threads)


# ---------------------------------------------------------------------------------------------
# Sections

def bench_build(scene, args, rays):
    rows = []
    for name, params in BUILD_CONFIGS:
        seconds, tree = timed(lambda: kdcast.KdTree(*scene.mesh, threads=args.threads, **params), args.repeat,
                              args.threads)
        trace, _ = timed(lambda: tree.intersect(*rays, threads=args.threads), args.repeat, args.threads)
        s = tree.stats
        rows.append(dict(section="build", scene=scene.name, config=name, params=params, build_s=seconds,
                         nodes=s["nodes"], leaves=s["leaves"], references=s["references"],
                         refs_per_triangle=s["references"] / max(1, s["triangles"]), memory_bytes=s["memory_bytes"],
                         bytes_per_triangle=s["memory_bytes"] / max(1, s["triangles"]), max_depth=s["max_depth"],
                         sah_cost=s["sah_cost"], sah_cost_default_constants=sah_cost(tree),
                         trace_s=trace, mrays_s=len(rays[0]) / trace / 1e6, build_plus_trace_s=seconds + trace))
        print(f"  build {scene.name:9} {name:22} {seconds:7.3f} s  {s['nodes']:8d} nodes  "
              f"SAH {rows[-1]['sah_cost_default_constants']:7.1f}  {rows[-1]['mrays_s']:5.2f} Mrays/s", flush=True)
    return rows


def bench_intersection(scene, args, tree, rays, rng):
    rows = []
    lower, upper = geometry.bounds(scene.mesh)
    batches = {"primary": rays,
               "random": geometry.random_rays(rng, args.rays, lower, upper),
               "aimed": geometry.rays_at_triangles(rng, scene.mesh, args.rays, lower, upper)}
    o, d = crossing_edge_rays(scene.mesh, scene.eye, rng, args.rays)
    batches["edges+vertices"] = (o.astype(np.float32), d.astype(np.float32))
    brute = kdcast.BruteForce(*scene.mesh)
    for kind, (o, d) in batches.items():
        ref = tree.intersect(o, d, threads=args.threads, intersector="float64")
        # The reference itself against the float64 linear list, on a sample the linear list affords.
        n = min(len(o), max(200, int(3e8 / max(1, scene.triangles))))
        pick = rng.choice(len(o), n, replace=False) if n < len(o) else np.arange(len(o))
        check = brute.intersect(o[pick], d[pick], threads=args.threads, intersector="float64")
        ref_mismatch = int((np.asarray(check.triangle) != np.asarray(ref.triangle)[pick]).sum())
        for test in INTERSECTORS:
            seconds, hits = timed(lambda: tree.intersect(o, d, threads=args.threads, intersector=test), args.repeat,
                                  args.threads)
            rows.append(dict(section="intersection", scene=scene.name, rays_kind=kind, config=test, seconds=seconds,
                             mrays_s=len(o) / seconds / 1e6, reference_checked_rays=int(n),
                             reference_mismatches=ref_mismatch, **accuracy(hits, ref)))
            r = rows[-1]
            print(f"  isect {scene.name:9} {kind:15} {test:10} {r['mrays_s']:6.2f} Mrays/s  hit {r['hit_agreement']:.6f}"
                  f"  tri {r['triangle_agreement']:.6f}  leaks {r['leaks']}", flush=True)
    return rows


def bench_extremes(args, rng):
    """Closed meshes moved to the robustness extremes: leaks and agreement per intersector."""
    rows = []
    meshes = {"icosphere": geometry.icosphere(3), "cube": geometry.subdivided_cube(4, (-1, -1, -1), (1, 1, 1))}
    for mesh_name, mesh in meshes.items():
        o0, d0 = edge_rays(mesh, rng, 100000)
        inner = np.broadcast_to(rng.uniform(-0.4, 0.4, 3), o0.shape)
        o0, d0 = np.concatenate([o0, inner]), np.concatenate([d0, d0 + o0 - inner])
        for scale, offset in EXTREMES:
            v, o, d = moved(mesh[0], o0, d0, scale, offset)
            tree = kdcast.KdTree(v, mesh[1])
            ref = kdcast.BruteForce(v, mesh[1]).intersect(o, d, intersector="float64")
            for test in INTERSECTORS:
                hits = tree.intersect(o, d, intersector=test)
                rows.append(dict(section="extremes", scene=mesh_name, scale=scale, offset=offset, config=test,
                                 **accuracy(hits, ref)))
            print(f"  extremes {mesh_name:9} scale {scale:g} offset {offset:g}: leaks "
                  + ", ".join(f"{r['config']} {r['leaks']}" for r in rows[-3:]), flush=True)
    return rows


def bench_render(scene, args, tree, exact_images):
    rows = []
    ks = kdcast.Scene(*scene.mesh)
    for mode, shading in SHADING.items():
        for test in INTERSECTORS:
            for scale in SCALES:
                seconds, image = render(scene, ks, tree, args.width, args.height, args.threads, args.repeat,
                                        scale, intersector=test, **shading)
                rows.append(dict(section="render", scene=scene.name, shading=mode, config=f"{test} x{scale:g}",
                                 intersector=test, resolution_scale=scale, frame_s=seconds,
                                 **image_error(image, exact_images[mode])))
        print(f"  render {scene.name:9} {mode:15} " + "  ".join(
            f"{r['config']} {r['frame_s'] * 1e3:.0f} ms/{r['mean_abs_error']:.1e}" for r in rows[-9:]), flush=True)
    return rows


def bench_shadow_offset(scenes_, args, trees, exact_images):
    rows = []
    for offset_mode in ("scaled", "fixed"):
        for scale, offset in extremes.SHADOW_CONFIGS:
            truth, in_shadow = extremes.render_pair(scale, offset, offset_mode)
            lit, shadow = truth == "lit", truth == "shadow"
            rows.append(dict(section="shadow_offset", scene="floor+sphere", config=offset_mode, scale=scale,
                             offset=offset, sure_lit=int(lit.sum()), acne=int((lit & in_shadow).sum()),
                             sure_shadow=int(shadow.sum()), leaks=int((shadow & ~in_shadow).sum())))
        for scene in scenes_:
            seconds, image = render(scene, kdcast.Scene(*scene.mesh), trees[scene.name], args.width, args.height,
                                    args.threads, args.repeat, shadow_offset=offset_mode, **SHADING["simple+shadows"])
            rows.append(dict(section="shadow_offset_cost", scene=scene.name, config=offset_mode, frame_s=seconds,
                             **image_error(image, exact_images[scene.name]["simple+shadows"])))
    for r in rows:
        print("  shadow " + ", ".join(f"{k} {v}" for k, v in r.items() if k != "section"), flush=True)
    return rows


def bench_presets(scene, args, rays, exact_images):
    rows = []
    ks = kdcast.Scene(*scene.mesh)
    for name in kdcast.PRESET_NAMES:
        p = kdcast.preset(name)
        build_s, tree = timed(lambda: kdcast.KdTree(*scene.mesh, threads=args.threads, **p["build"]), args.repeat,
                              args.threads)
        trace_s, hits = timed(lambda: tree.intersect(*rays, threads=args.threads, **p["query"]), args.repeat,
                              args.threads)
        ref = tree.intersect(*rays, threads=args.threads, intersector="float64")
        for mode in ("simple+shadows", "brdf+shadows"):
            frame_s, image = render(scene, ks, tree, args.width, args.height, args.threads, args.repeat,
                                    p["resolution_scale"], **p["render"], **SHADING[mode])
            rows.append(dict(section="preset", scene=scene.name, config=name, shading=mode, build_s=build_s,
                             nodes=tree.stats["nodes"], primary_mrays_s=len(rays[0]) / trace_s / 1e6,
                             frame_s=frame_s, build_plus_frame_s=build_s + frame_s,
                             **image_error(image, exact_images[mode]),
                             **{"primary_" + k: v for k, v in accuracy(hits, ref).items()}))
            r = rows[-1]
            print(f"  preset {scene.name:9} {name:9} {mode:15} build {build_s:.3f} s frame {frame_s * 1e3:.1f} ms "
                  f"mean err {r['mean_abs_error']:.2e} differ {r['pixels_differing']:.4f}", flush=True)
    return rows


# ---------------------------------------------------------------------------------------------
# Output

def pareto(points):
    """Indices of the points not dominated in (time, error), both smaller-is-better."""
    front = []
    for i, (t, e) in enumerate(points):
        if not any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for j, (t2, e2) in enumerate(points) if j != i):
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def plot(records, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floor = 1e-10  # an error of exactly 0 is drawn here (log axis)
    fig, axes = plt.subplots(1, 3, figsize=(18, 6))
    scene_names = list(dict.fromkeys(r["scene"] for r in records if r["section"] == "render"))
    colours = dict(zip(scene_names, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    markers = {"watertight": "o", "fast": "^", "float64": "s"}
    label_offsets = {"draft": (8, 8), "balanced": (8, 14), "exact": (8, -14)}

    ax = axes[0]
    for scene in scene_names:
        rows = [r for r in records if r["section"] == "render" and r["scene"] == scene and r["shading"] == "simple+shadows"]
        pts = [(r["frame_s"] * 1e3, max(r["mean_abs_error"], floor)) for r in rows]
        for r, (t, e) in zip(rows, pts):
            ax.scatter(t, e, marker=markers[r["intersector"]], s=15 + 60 * r["resolution_scale"],
                       color=colours[scene], alpha=0.5, edgecolors="none")
        front = pareto(pts)
        ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], color=colours[scene], lw=1, alpha=0.8)
        for r in (r for r in records if r["section"] == "preset" and r["scene"] == scene and r["shading"] == "simple+shadows"):
            t, e = r["frame_s"] * 1e3, max(r["mean_abs_error"], floor)
            ax.scatter(t, e, marker="*", s=280, color=colours[scene], edgecolors="black", linewidths=0.8, zorder=5)
            ax.annotate(r["config"].capitalize(), (t, e), textcoords="offset points", xytext=label_offsets[r["config"]],
                        fontsize=8, color=colours[scene])
    ax.set(xscale="log", yscale="log", xlabel="frame time (ms)",
           ylabel=f"mean abs error vs the exact full-resolution render ({floor:g}: none)",
           title="Render, simple + shadows: frame time against image error")
    for name, m in markers.items():
        ax.scatter([], [], marker=m, color="grey", label=name)
    ax.scatter([], [], marker="*", s=120, color="grey", edgecolors="black", label="preset (its own tree)")
    for scene in scene_names:
        ax.plot([], [], color=colours[scene], label=f"{scene}: Pareto front")
    ax.legend(fontsize=7, loc="center right")
    ax.text(0.02, 0.02, "marker size: resolution scale 1, 1/2, 1/4 (upscaled)", transform=ax.transAxes, fontsize=7)

    ax = axes[1]
    leaks = {t: sum(r["leaks"] for r in records if r["section"] == "extremes" and r["config"] == t) for t in INTERSECTORS}
    for scene in scene_names:
        rows = [r for r in records if r["section"] == "intersection" and r["scene"] == scene]
        for test in INTERSECTORS:
            mine = [r for r in rows if r["config"] == test]
            primary = next(r for r in mine if r["rays_kind"] == "primary")
            wrong = sum(r["disagreeing_rays"] for r in mine) / max(1, sum(r["rays"] for r in mine))
            ax.scatter(1.0 / primary["mrays_s"], max(wrong, floor), marker=markers[test], s=70, color=colours[scene])
    for test in INTERSECTORS:
        ax.scatter([], [], marker=markers[test], color="grey", label=f"{test}: {leaks[test]} leaks at the extremes")
    ax.legend(fontsize=7, loc="center right")
    ax.set(xscale="log", yscale="log", xlabel="µs per primary ray (closest hit)",
           ylabel=f"fraction of rays disagreeing with float64 ({floor:g}: none)",
           title="Intersection test: time against disagreement")

    ax = axes[2]
    for scene in scene_names:
        rows = [r for r in records if r["section"] == "build" and r["scene"] == scene]
        pts = [(r["build_s"], r["trace_s"]) for r in rows]
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], color=colours[scene], s=25, label=scene)
        front = pareto(pts)
        ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], color=colours[scene], lw=1)
        for i in front:
            ax.annotate(rows[i]["config"], pts[i], textcoords="offset points", xytext=(4, 3), fontsize=6)
    ax.set(xscale="log", yscale="log", xlabel="build time (s)", ylabel="closest-hit time of one primary frame (s)",
           title="Build knobs: build time against trace time (front labelled)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fmt(x, spec=".3g"):
    if isinstance(x, float):
        return "inf" if math.isinf(x) else format(x, spec)
    return str(x)


def table(rows, columns):
    lines = ["| " + " | ".join(h for h, _ in columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(fn(r) if callable(fn) else fmt(r.get(fn)) for _, fn in columns) + " |")
    return "\n".join(lines)


def markdown(records, info, args):
    sec = lambda name: [r for r in records if r["section"] == name]  # noqa: E731
    out = [f"# kdcast speed versus accuracy ({info['date']})", "",
           f"{info['cpu_model']}, {info['cpus']} CPUs, {args.threads} thread(s), best of {args.repeat} "
           f"({'CPU' if args.threads == 1 else 'wall'} seconds); "
           f"load average at start {info['load_average_at_start']}. Frames are {args.width} x {args.height}.", ""]
    out += ["## Presets", "", table(sec("preset"), [
        ("scene", "scene"), ("preset", "config"), ("shading", "shading"), ("build (s)", "build_s"),
        ("nodes", "nodes"), ("primary Mrays/s", "primary_mrays_s"), ("frame (ms)", lambda r: fmt(r["frame_s"] * 1e3)),
        ("build + frame (s)", "build_plus_frame_s"), ("max err", "max_abs_error"), ("mean err", "mean_abs_error"),
        ("PSNR (dB)", "psnr_db"), ("pixels differing", "pixels_differing"),
        ("rays ≠ float64", "primary_disagreeing_rays")]), ""]
    out += ["## Build knobs", "", "SAH (default K) is the tree's SAH cost re-evaluated with K_T = 15, K_I = 20, so "
            "trees built with other constants compare; trace: closest hit of one primary frame.", "",
            table(sec("build"), [
                ("scene", "scene"), ("config", "config"), ("build (s)", "build_s"), ("nodes", "nodes"),
                ("refs/tri", "refs_per_triangle"), ("bytes/tri", "bytes_per_triangle"), ("depth", "max_depth"),
                ("SAH (as built)", "sah_cost"), ("SAH (default K)", "sah_cost_default_constants"),
                ("Mrays/s", "mrays_s"), ("build + trace (s)", "build_plus_trace_s")]), ""]
    out += ["## Intersection tests", "", "Reference: kdcast's float64 test on the default tree; `ref ≠ brute`: its "
            "mismatches against the float64 linear list on the sample checked.", "", table(sec("intersection"), [
                ("scene", "scene"), ("rays", "rays_kind"), ("test", "config"), ("Mrays/s", "mrays_s"),
                ("hit/miss agree", lambda r: fmt(r["hit_agreement"], ".6f")),
                ("triangle agree", lambda r: fmt(r["triangle_agreement"], ".6f")),
                ("agree (ties)", lambda r: fmt(r["triangle_or_tie_agreement"], ".6f")),
                ("disagreeing", "disagreeing_rays"), ("leaks", "leaks"), ("of rays", "rays"),
                ("ref ≠ brute", lambda r: f"{r['reference_mismatches']} / {r['reference_checked_rays']}")]), ""]
    ext = sec("extremes")
    out += ["## Rays at shared edges and vertices, at the robustness extremes", "",
            "Closed meshes scaled and moved, rays from inside aimed exactly at every vertex and edge point; "
            "reference: the float64 linear list. Leaks: rays the reference hits and the test misses.", "",
            table([r for r in ext if r["config"] == "watertight"], [
                ("mesh", "scene"), ("scale", "scale"), ("offset", "offset"), ("rays", "rays"),
                *[(f"{t} leaks / disagreeing", (lambda t: lambda r: "{} / {}".format(*next(
                    (x["leaks"], x["disagreeing_rays"]) for x in ext if x["scene"] == r["scene"] and x["scale"] == r["scale"]
                    and x["offset"] == r["offset"] and x["config"] == t)))(t)) for t in INTERSECTORS]]), ""]
    out += ["## Rendering: resolution scale and intersector (simple + shadows)", "",
            "Error against the exact (float64, full resolution) render of the same shading; 'differing': pixels "
            "with a channel off by more than 1/255.", "", table(
                [r for r in sec("render") if r["shading"] == "simple+shadows"], [
                    ("scene", "scene"), ("config", "config"), ("frame (ms)", lambda r: fmt(r["frame_s"] * 1e3)),
                    ("max err", "max_abs_error"), ("mean err", "mean_abs_error"), ("PSNR (dB)", "psnr_db"),
                    ("differing", "pixels_differing")]), ""]
    out += ["## Rendering: shading modes (watertight, full resolution)", "", table(
        [r for r in sec("render") if r["intersector"] == "watertight" and r["resolution_scale"] == 1.0], [
            ("scene", "scene"), ("shading", "shading"), ("frame (ms)", lambda r: fmt(r["frame_s"] * 1e3)),
            ("max err", "max_abs_error"), ("mean err", "mean_abs_error"), ("differing", "pixels_differing")]), ""]
    out += ["## Shadow offset", "", "Floor and sphere of tests/native/test_extremes_scale.py: acne = surely lit "
            "pixels shadowed, leaks = surely shadowed pixels lit.", "", table(sec("shadow_offset"), [
                ("offset", "config"), ("scale", "scale"), ("translation", "offset"), ("sure lit", "sure_lit"),
                ("acne", "acne"), ("sure shadow", "sure_shadow"), ("leaks", "leaks")]), "",
            table(sec("shadow_offset_cost"), [
                ("scene", "scene"), ("offset", "config"), ("frame (ms)", lambda r: fmt(r["frame_s"] * 1e3)),
                ("mean err", "mean_abs_error"), ("differing", "pixels_differing")]), ""]
    return "\n".join(out)


def write_csv(records, path):
    keys = list(dict.fromkeys(k for r in records for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in records:
            w.writerow({k: json.dumps(v) if isinstance(v, dict) else v for k, v in r.items()})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out", help="folder for tradeoff.json/.csv/.md and tradeoff_pareto.png")
    ap.add_argument("--quick", action="store_true", help="goal-10k and the bunny, smaller frames, fewer rays")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=None, help="best of this many runs (default 3, --quick 2)")
    ap.add_argument("--replot", metavar="JSON", help="only rewrite the .md and .png from an earlier tradeoff.json")
    args = ap.parse_args(argv)
    if args.replot:
        with open(args.replot) as f:
            saved = json.load(f)
        args.threads, args.repeat, args.width, args.height = (saved[k] for k in ("threads", "repeat", "width", "height"))
        folder = os.path.dirname(os.path.abspath(args.replot))
        with open(os.path.join(folder, "tradeoff.md"), "w") as f:
            f.write(markdown(saved["records"], saved["machine"], args) + "\n")
        plot(saved["records"], os.path.join(folder, "tradeoff_pareto.png"))
        return
    args.repeat = args.repeat or (2 if args.quick else 3)
    args.width, args.height = (320, 240) if args.quick else (640, 480)
    args.rays = 20000 if args.quick else 100000
    os.makedirs(args.out, exist_ok=True)
    info = machine_info()
    info["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    started = time.perf_counter()
    rng = np.random.default_rng(7)

    all_scenes = scenes(args.quick)
    records, trees, exact = [], {}, {}
    for scene in all_scenes:
        print(f"{scene.name}: {scene.triangles} triangles", flush=True)
        rays = primary_rays(scene, args.width, args.height)
        records += bench_build(scene, args, rays)
        tree = trees[scene.name] = kdcast.KdTree(*scene.mesh, threads=args.threads)
        exact_tree = kdcast.KdTree(*scene.mesh, threads=args.threads, **kdcast.preset("exact")["build"])
        ks = kdcast.Scene(*scene.mesh)
        exact[scene.name] = {mode: render(scene, ks, exact_tree, args.width, args.height, args.threads, 1,
                                          **kdcast.preset("exact")["render"], **shading)[1]
                             for mode, shading in SHADING.items()}
        records += bench_intersection(scene, args, tree, rays, rng)
        records += bench_render(scene, args, tree, exact[scene.name])
        records += bench_presets(scene, args, rays, exact[scene.name])
    records += bench_extremes(args, rng)
    records += bench_shadow_offset(all_scenes, args, trees, exact)

    info["seconds"] = time.perf_counter() - started
    with open(os.path.join(args.out, "tradeoff.json"), "w") as f:
        json.dump(dict(machine=info, threads=args.threads, repeat=args.repeat, width=args.width, height=args.height,
                       presets=kdcast.PRESETS, records=records), f, indent=1, default=float)
    write_csv(records, os.path.join(args.out, "tradeoff.csv"))
    with open(os.path.join(args.out, "tradeoff.md"), "w") as f:
        f.write(markdown(records, info, args) + "\n")
    plot(records, os.path.join(args.out, "tradeoff_pareto.png"))
    print(f"bench_tradeoff: wrote {args.out}/tradeoff.json, .csv, .md and tradeoff_pareto.png "
          f"in {info['seconds']:.0f} s")


if __name__ == "__main__":
    main()
