"""Real scanned meshes for the peer benchmark, from Debian's glmark2-data package, and the two tiny
readers they need: Wavefront OBJ (the Stanford bunny) and Autodesk 3DS (the horse, the cat and an
asteroid). numpy only.

    python bench/real_meshes.py [--cache DIR]      fetch, unpack and print what is there

The package is fetched with `apt-get download glmark2-data` into a cache folder and unpacked there
with `dpkg-deb -x`; nothing is installed system-wide. An already unpacked tree is used as it is.
"""
from __future__ import annotations

import argparse
import glob
import os
import struct
import subprocess

import numpy as np

PACKAGE = "glmark2-data"
MODELS = os.path.join("usr", "share", "glmark2", "models")
# name -> (file in MODELS, reader); what bench_peers.py calls a "real" scene.
REAL_MESHES = {
    "bunny": ("bunny.obj", "obj"),
    "horse": ("horse.3ds", "3ds"),
    "cat": ("cat.3ds", "3ds"),
    "asteroid": ("asteroid-high.3ds", "3ds"),
}


def default_cache_dir():
    return os.environ.get("KDCAST_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "kdcast"))


def fetch_glmark2(cache_dir=None):
    """The unpacked glmark2-data tree in `cache_dir` (downloading and unpacking it if missing)."""
    cache_dir = os.path.abspath(cache_dir or default_cache_dir())
    root = os.path.join(cache_dir, PACKAGE)
    if os.path.isfile(os.path.join(root, MODELS, "bunny.obj")):
        return root
    os.makedirs(cache_dir, exist_ok=True)
    debs = glob.glob(os.path.join(cache_dir, PACKAGE + "_*.deb"))
    if not debs:
        try:
            subprocess.run(["apt-get", "download", PACKAGE], cwd=cache_dir, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", "") or str(exc)
            raise RuntimeError("could not fetch {} with 'apt-get download' into {}: {} "
                               "(run 'apt-get update' first, or unpack the package there yourself)"
                               .format(PACKAGE, cache_dir, detail.strip())) from exc
        debs = glob.glob(os.path.join(cache_dir, PACKAGE + "_*.deb"))
    subprocess.run(["dpkg-deb", "-x", sorted(debs)[-1], root], check=True)
    return root


def read_obj(path):
    """(vertices (V, 3) float32, triangles (F, 3) int32) of an OBJ file's `v` and `f` records.

    Faces may be triangles, quads or larger polygons (fan-triangulated from their first corner),
    with corners written `i`, `i/t`, `i//n` or `i/t/n`; negative indices count back from the last
    vertex read so far, as the format says. Everything else (normals, texture coordinates, groups,
    materials) is ignored."""
    vertices, triangles = [], []
    with open(path, "r", errors="replace") as f:
        for number, line in enumerate(f, 1):
            fields = line.split()
            if not fields:
                continue
            if fields[0] == "v":
                vertices.append([float(x) for x in fields[1:4]])
            elif fields[0] == "f":
                corners = []
                for corner in fields[1:]:
                    i = int(corner.split("/", 1)[0])
                    corners.append(i - 1 if i > 0 else len(vertices) + i)
                if len(corners) < 3:
                    raise ValueError("{}:{}: a face needs at least 3 corners".format(path, number))
                if min(corners) < 0 or max(corners) >= len(vertices):
                    raise ValueError("{}:{}: face index out of range (1..{})".format(path, number, len(vertices)))
                triangles.extend((corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1))
    return (np.asarray(vertices, dtype=np.float32).reshape(-1, 3),
            np.asarray(triangles, dtype=np.int32).reshape(-1, 3))


# 3DS chunk ids: the main chunk, the 3D editor, a named object, its triangle mesh, the mesh's
# vertex list and face list. Everything else is skipped by its length.
_MAIN, _EDITOR, _OBJECT, _TRIMESH, _VERTICES, _FACES = 0x4D4D, 0x3D3D, 0x4000, 0x4100, 0x4110, 0x4120


def read_3ds(path):
    """(vertices, triangles) of every triangle mesh in a 3DS file, merged (vertices as stored:
    3DS keeps them in world space already)."""
    with open(path, "rb") as f:
        data = f.read()
    meshes = []

    def walk(begin, end):
        pos = begin
        while pos + 6 <= end:
            chunk, length = struct.unpack_from("<HI", data, pos)
            if length < 6 or pos + length > end:
                raise ValueError("{}: bad chunk 0x{:04x} at byte {}".format(path, chunk, pos))
            body = pos + 6
            if chunk in (_MAIN, _EDITOR, _TRIMESH):
                walk(body, pos + length)
            elif chunk == _OBJECT:
                name_end = data.index(b"\0", body)
                walk(name_end + 1, pos + length)
            elif chunk == _VERTICES:
                (n,) = struct.unpack_from("<H", data, body)
                meshes.append([np.frombuffer(data, "<f4", 3 * n, body + 2).reshape(n, 3), None])
            elif chunk == _FACES and meshes:
                (n,) = struct.unpack_from("<H", data, body)
                faces = np.frombuffer(data, "<u2", 4 * n, body + 2).reshape(n, 4)
                meshes[-1][1] = faces[:, :3]  # the 4th value is the edge-visibility flags
            pos += length

    walk(0, len(data))
    vertices, triangles, base = [], [], 0
    for v, t in meshes:
        if t is None:
            continue
        vertices.append(v)
        triangles.append(t.astype(np.int64) + base)
        base += len(v)
    if not vertices:
        raise ValueError("{}: no triangle mesh found".format(path))
    return (np.ascontiguousarray(np.concatenate(vertices), dtype=np.float32),
            np.ascontiguousarray(np.concatenate(triangles), dtype=np.int32))


def load_real_mesh(name, cache_dir=None):
    """One of REAL_MESHES, fetched on first use."""
    filename, kind = REAL_MESHES[name]
    path = os.path.join(fetch_glmark2(cache_dir), MODELS, filename)
    return read_obj(path) if kind == "obj" else read_3ds(path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cache", default=None, help="cache folder (default $KDCAST_CACHE or ~/.cache/kdcast)")
    args = parser.parse_args(argv)
    root = fetch_glmark2(args.cache)
    print("unpacked {} in {}".format(PACKAGE, root))
    for name in REAL_MESHES:
        v, t = load_real_mesh(name, args.cache)
        print("  {:8s} {:8d} vertices {:8d} triangles, box {} .. {}".format(
            name, len(v), len(t), np.round(v.min(0), 3), np.round(v.max(0), 3)))


if __name__ == "__main__":
    main()
