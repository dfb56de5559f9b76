"""Blender's own ray casts next to kdcast, in one Blender process (a peer of bench/bench_peers.py).

    blender -b --factory-startup --python-exit-code 1 -P blender_scripts/bench_mathutils.py \
        -- SCENE.npz OUT.json [--inner 3] [--mathutils-rays 65536] [--scene-rays 8192]

SCENE.npz is a scene file bench_peers.py writes (vertices, triangles, primary and shadow rays).
Three peers, each timed as bench/peer_runners.py times the others and written in its result
format next to OUT.json (OUT-<peer>.npz, listed in OUT.json):

- mathutils: `BVHTree.FromPolygons(vertices, polygons)` from the same arrays (as Python lists,
  converted before the clock starts), then the loop a Blender user writes,
  `for o, d in rays: tree.ray_cast(o, d)` (closest hit) and `tree.ray_cast(o, d, distance)`
  (occlusion), on an evenly spread subset of --mathutils-rays rays of each kind;
- scene_ray_cast: a mesh object made from the arrays, linked into the scene, the evaluated
  depsgraph, then `scene.ray_cast(depsgraph, o, d)` per ray (its build time includes the first
  ray cast, which builds Blender's BVH), on --scene-rays rays;
- kdcast_blender: the add-on's bundled kdcast module (threads=1) on all rays, batched, so the
  ratio to mathutils is measured in the same process. Skipped, with the reason, if the bundled
  module does not load (run scripts/setup.sh, which bundles it).
"""
import argparse
import json
import os
import sys

import bpy
import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

SCRIPTS = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, SCRIPTS)
sys.path.insert(0, os.path.join(os.path.dirname(SCRIPTS), "bench"))
import headless  # noqa: E402
import peer_runners  # noqa: E402  (the measurement and result format every peer shares)

MESH_NAME = "kdcast bench mesh"


def as_python_rays(o, d):
    """The rays as a Blender script holds them: lists of tuples, and each direction's length (the
    occlusion query's distance is t_max times it; ray_cast normalises the direction itself)."""
    lengths = np.linalg.norm(d.astype(np.float64), axis=1).tolist()
    return [tuple(map(float, x)) for x in o], [tuple(map(float, x)) for x in d], lengths


def mathutils_peer(scene):
    vertices = [tuple(map(float, v)) for v in scene["vertices"]]
    polygons = [tuple(map(int, t)) for t in scene["triangles"]]

    def build():
        return BVHTree.FromPolygons(vertices, polygons)

    def closest(tree, origins, directions, lengths):
        triangle, t = [], []
        for o, d in zip(origins, directions):
            location, normal, index, distance = tree.ray_cast(o, d)
            triangle.append(-1 if index is None else index)
            t.append(np.inf if index is None else distance)
        return np.array(triangle), np.array(t)

    def occluded(tree, origins, directions, lengths, t_max):
        return np.array([tree.ray_cast(o, d, n * t_max)[2] is not None
                         for o, d, n in zip(origins, directions, lengths)])

    return build, closest, occluded, as_python_rays


def scene_ray_cast_peer(scene):
    v, tri = scene["vertices"], scene["triangles"]

    # The factory start-up scene's cube would be hit too: only the benchmark's mesh may be there.
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)

    def build():
        mesh = bpy.data.meshes.new(MESH_NAME)
        mesh.vertices.add(len(v))
        mesh.vertices.foreach_set("co", v.astype(np.float32).ravel())
        mesh.loops.add(3 * len(tri))
        mesh.loops.foreach_set("vertex_index", tri.astype(np.int32).ravel())
        mesh.polygons.add(len(tri))
        mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(tri), 3, dtype=np.int32))
        mesh.polygons.foreach_set("loop_total", np.full(len(tri), 3, dtype=np.int32))
        mesh.update()
        obj = bpy.data.objects.new(MESH_NAME, mesh)
        bpy.context.scene.collection.objects.link(obj)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        # The first ray cast builds Blender's BVH of the evaluated mesh: part of the build.
        bpy.context.scene.ray_cast(depsgraph, Vector(scene["origins"][0]), Vector(scene["directions"][0]))
        return depsgraph

    def closest(depsgraph, origins, directions, lengths):
        sc = bpy.context.scene
        triangle, t = [], []
        for o, d in zip(origins, directions):
            hit, location, normal, index, obj, matrix = sc.ray_cast(depsgraph, o, d)
            triangle.append(index if hit else -1)
            t.append((location - Vector(o)).length if hit else np.inf)
        return np.array(triangle), np.array(t)

    def occluded(depsgraph, origins, directions, lengths, t_max):
        sc = bpy.context.scene
        return np.array([sc.ray_cast(depsgraph, o, d, distance=n * t_max)[0]
                         for o, d, n in zip(origins, directions, lengths)])

    return build, closest, occluded, as_python_rays


def bundled_kdcast():
    """The add-on's bundled kdcast module, or (None, why not)."""
    try:
        headless.load_addon()
    except headless.HeadlessError as exc:
        return None, str(exc)
    native = headless.addon_module("native")
    module = native.load()
    return module, (None if module is not None else native.error())


def kdcast_peer(scene, module):
    v, tri = scene["vertices"], scene["triangles"]

    def build():
        return module.KdTree(v, tri, threads=1)

    def closest(tree, o, d):
        hits = tree.intersect(o, d, threads=1)
        return np.asarray(hits.triangle), np.asarray(hits.t)

    def occluded(tree, o, d, t_max):
        return np.asarray(tree.occluded(o, d, t_max, threads=1))

    return build, closest, occluded, None


def main():
    parser = argparse.ArgumentParser(prog="bench_mathutils.py")
    parser.add_argument("scene")
    parser.add_argument("out")
    parser.add_argument("--inner", type=int, default=3)
    parser.add_argument("--mathutils-rays", type=int, default=65_536)
    parser.add_argument("--scene-rays", type=int, default=8_192)
    args = parser.parse_args(headless.script_arguments())
    scene = peer_runners.load_scene(args.scene)
    prefix = os.path.splitext(os.path.abspath(args.out))[0]
    summary = {"blender": bpy.app.version_string}

    module, why = bundled_kdcast()
    peers = [("mathutils", mathutils_peer(scene), args.mathutils_rays, args.inner),
             ("scene_ray_cast", scene_ray_cast_peer(scene), args.scene_rays, 1)]
    if module is not None:
        peers.append(("kdcast_blender", kdcast_peer(scene, module), None, args.inner))
    else:
        summary["kdcast_blender"] = {"skipped": "the add-on's bundled kdcast did not load: {}".format(why)}
        print("bench_mathutils: skipping kdcast in Blender: {}".format(why))
    for name, (build, closest, occluded, prepare), budget, inner in peers:
        meta, ci, triangle, t, oi, occ = peer_runners.measure(build, closest, occluded, scene, inner, budget, budget,
                                                              prepare)
        meta.update({"peer": name, "threads": 1, "info": {"blender": bpy.app.version_string, "query_threads": 1}})
        path = "{}-{}.npz".format(prefix, name)
        peer_runners.write_result(path, meta, ci, triangle, t, oi, occ)
        summary[name] = {"result": path, **{k: v for k, v in meta.items() if not isinstance(v, dict)}}
        print("bench_mathutils: {:15s} build {:.3f} s, closest {:.3f} Mrays/s on {} rays, occluded {:.3f} Mrays/s"
              .format(name, meta["build_seconds"], meta["closest_mrays"], meta["closest_rays"], meta["occluded_mrays"]))
    if module is not None:
        headless.addon_loader.unload_addon()
    with open(args.out, "w") as f:
        json.dump(summary, f, indent=2)


if __name__ == "__main__":
    main()
