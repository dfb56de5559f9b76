"""Real-world meshes for the benchmarks: a small numpy OBJ reader and the Stanford bunny.

The bunny (69,666 triangles) comes from Debian's glmark2-data package: `apt-get download` fetches
the .deb into a cache folder (never installed system-wide) and `dpkg-deb -x` unpacks it there.
"""
import glob
import os
import subprocess

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CACHE = os.environ.get("KDCAST_MESH_CACHE", os.path.join(REPO, ".cache", "real_meshes"))
BUNNY = os.path.join("usr", "share", "glmark2", "models", "bunny.obj")


def load_obj(path):
    """(vertices (V,3) float32, triangles (F,3) int32) of an OBJ file's `v` and `f` lines.
    Faces may use v, v/vt, v/vt/vn or v//vn and negative (relative) indices; polygons are fanned."""
    vertices, triangles = [], []
    with open(path) as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                vertices.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                ids = [int(p.split("/")[0]) for p in parts[1:]]
                ids = [i - 1 if i > 0 else len(vertices) + i for i in ids]
                triangles += [[ids[0], ids[k], ids[k + 1]] for k in range(1, len(ids) - 1)]
    return np.asarray(vertices, dtype=np.float32), np.asarray(triangles, dtype=np.int32).reshape(-1, 3)


def _glmark2_root():
    root = os.path.join(CACHE, "glmark2-data")
    if not os.path.exists(os.path.join(root, BUNNY)):
        os.makedirs(CACHE, exist_ok=True)
        debs = glob.glob(os.path.join(CACHE, "glmark2-data_*.deb"))
        if not debs:
            subprocess.run(["apt-get", "download", "glmark2-data"], cwd=CACHE, check=True)
            debs = glob.glob(os.path.join(CACHE, "glmark2-data_*.deb"))
        subprocess.run(["dpkg-deb", "-x", debs[0], root], check=True)
    return root


def bunny():
    """The Stanford bunny from glmark2-data: (vertices, triangles)."""
    return load_obj(os.path.join(_glmark2_root(), BUNNY))
