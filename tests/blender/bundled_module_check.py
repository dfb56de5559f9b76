"""Import the kdcast bundled in an add-on folder with this Python and trace rays against brute force.

    python3.12 tests/blender/bundled_module_check.py ADDON_FOLDER     # prints one JSON line

Run by test_packaging.py with each supported CPython, 3.12 included (no Blender release runs it,
but distributions' Blenders do, and no bpy wheel exists for it). The kd-tree's hits must equal the
linear list's exactly (same watertight test), and the module must be the file for this Python.
"""

import importlib.machinery
import json
import os
import sys

import numpy as np


def main(addon_folder):
    sys.path.insert(0, os.path.join(addon_folder, "_vendor"))
    import kdcast

    rng = np.random.default_rng(7)
    # A soup of 300 small triangles in the unit cube, and 2,000 rays from outside it through it.
    centres = rng.uniform(0.0, 1.0, (300, 1, 3))
    vertices = (centres + rng.normal(0.0, 0.05, (300, 3, 3))).reshape(-1, 3).astype(np.float32)
    triangles = np.arange(len(vertices), dtype=np.int32).reshape(-1, 3)
    origins = rng.uniform(-1.0, 2.0, (2000, 3)).astype(np.float32)
    directions = (rng.uniform(0.2, 0.8, (2000, 3)) - origins).astype(np.float32)
    tree = kdcast.KdTree(vertices, triangles)
    got = tree.intersect(origins, directions)
    want = kdcast.BruteForce(vertices, triangles).intersect(origins, directions)
    hits = np.asarray(want.triangle) >= 0
    same = all(np.array_equal(getattr(got, field), getattr(want, field))
               for field in ("triangle", "t", "u", "v"))
    suffix = next(s for s in importlib.machinery.EXTENSION_SUFFIXES
                  if kdcast._kdcast.__file__.endswith(s))
    print("MODULE_RESULT " + json.dumps({
        "python": "%d.%d" % sys.version_info[:2], "module": kdcast._kdcast.__file__,
        "suffix": suffix, "nodes": tree.stats["nodes"], "rays": len(origins),
        "hits": int(hits.sum()), "same_as_brute_force": same}))


main(sys.argv[1])
