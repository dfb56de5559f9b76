"""kdcast.estimate_build_memory: the bytes a KdTree or an InstanceTree build needs at its peak,
before building it, so a caller (the Blender add-on's memory guard) can refuse a build that would
not fit instead of letting the system kill the process.

The estimate is a sum of parts, each from counts and a size per element:

* the mesh the tree keeps: 12 bytes per vertex, 49 per triangle (positions, index triples, the
  corners stored again per triangle for the hot loop, one shape byte);
* the build's working set at the root, where it is largest: 124 bytes per triangle (a reference
  of 28 bytes, then 6 sort keys of 8 bytes and their sort buffer per triangle, over 3 axes);
* bytes per reference for the rest: the pending children's references, the output's nodes and
  leaf lists while they grow, and the other threads' work. Measured: see below;
* for an InstanceTree, each mesh tree as it is kept (mesh + 19.5 bytes per reference, the largest
  measured), the largest mesh build's working set on top, and 300 bytes per instance.

References are only known once a tree is built. Pass ``references=`` when an earlier build of the
same geometry said (its ``stats["references"]``); otherwise ``REFERENCES_PER_TRIANGLE`` of them are
assumed, the most of the real meshes measured (the bunny has 4.7, GOAL scenes 2.4 to 2.7; a random
soup of overlapping triangles reaches 6.8, whose extra references are made deep in the tree where
nodes are small, so the per-reference sizes below still cover it).

The constants were measured with ``bench/bench_memory.py`` (peak resident size of each build in a
fresh process) on GOAL scenes of 10k to 2M triangles, a random soup, a teapot in a stadium, the
glmark2 bunny and InstanceTrees of 1,000 and 100,000 bunnies, at 1 and 2 threads, both
algorithms, and set just above the largest measured value: docs/benchmarks.md, "Build memory",
has the table. The estimate covers kdcast's own allocations, not the caller's numpy arrays.
"""
from __future__ import annotations

import operator

BYTES_PER_VERTEX = 12
BYTES_PER_TRIANGLE = 49
ROOT_WORKING_BYTES_PER_TRIANGLE = 124
# Beyond the root's working set, per reference: (algorithm, parallel) -> bytes. Largest measured
# over two runs: nlog2n 35.4 / 64.0, nlogn 51.4 / 70.2 (1 / 2 threads; the bunny, and GOAL 10k at
# nlog2n with 2 threads). Peaks vary by ~20% from run to run (the allocator): hence the margin.
BYTES_PER_REFERENCE = {("nlog2n", False): 45, ("nlog2n", True): 75, ("nlogn", False): 60, ("nlogn", True): 85}
# A finished tree's nodes (8 bytes and a byte of empty-child flags each) and leaf lists per
# reference (largest measured: 19.0, the bunny at leaf_block 1).
KEPT_BYTES_PER_REFERENCE = 19.5
BYTES_PER_INSTANCE = 300  # largest measured: 233 at 1 thread, 249 at 2 (100,000 bunnies)
REFERENCES_PER_TRIANGLE = 5.0
# Thread stacks, the module's own tables, allocator slack: measured builds of 10k triangles.
FIXED_BYTES = 4 << 20


def _counts(value, name):
    if isinstance(value, bool):
        raise TypeError(f"{name} must be a count or a sequence of counts, got bool")
    try:
        return [operator.index(value)], False
    except TypeError:
        pass
    try:
        counts = [operator.index(v) for v in value]
    except TypeError:
        raise TypeError(f"{name} must be a count or a sequence of counts (one per mesh), got "
                        f"{type(value).__name__}") from None
    return counts, True


def estimate_build_memory(triangles, vertices=None, *, references=None, instances=None, algorithm="nlog2n",
                          threads=None):
    """Peak bytes of kdcast's own allocations for a build, an upper estimate.

    triangles: the triangle count of one KdTree (a flattened scene), or a sequence of them, one
    per unique mesh of an InstanceTree. vertices: the vertex count(s) alike (None: as many as
    triangles, more than a closed mesh's half). references: the reference count(s) if an earlier
    build said (None: REFERENCES_PER_TRIANGLE per triangle). instances: the InstanceTree's
    instance count (None: no InstanceTree, only the KdTrees). algorithm and threads as KdTree's
    (threads None: all cores, counted as parallel when the machine has more than one).

    Returns an int, bytes. Compare it with the memory available; see this module's docstring for
    the parts and where the sizes come from.
    """
    from ._kdcast import hardware_threads

    tri, many = _counts(triangles, "triangles")
    vert = tri if vertices is None else _counts(vertices, "vertices")[0]
    refs = ([round(REFERENCES_PER_TRIANGLE * f) for f in tri] if references is None
            else _counts(references, "references")[0])
    if len(vert) != len(tri) or len(refs) != len(tri):
        raise ValueError(f"triangles, vertices and references must have one count per mesh, got {len(tri)}, "
                         f"{len(vert)} and {len(refs)}")
    for name, values in (("triangles", tri), ("vertices", vert), ("references", refs)):
        if any(v < 0 for v in values):
            raise ValueError(f"{name} must be >= 0, got {min(values)}")
    if algorithm not in ("nlog2n", "nlogn"):
        raise ValueError(f"algorithm must be 'nlog2n' or 'nlogn', got {algorithm!r}")
    if threads is not None and (isinstance(threads, bool) or operator.index(threads) < 1):
        raise ValueError(f"threads must be >= 1 (or None for all cores), got {threads!r}")
    parallel = (hardware_threads() if threads is None else operator.index(threads)) > 1
    if instances is not None:
        instances = operator.index(instances)
        if instances < 0:
            raise ValueError(f"instances must be >= 0, got {instances}")
    elif many and len(tri) != 1:
        raise ValueError("several meshes are an InstanceTree's: give instances=")

    per_ref = BYTES_PER_REFERENCE[(algorithm, parallel)]
    mesh = [BYTES_PER_VERTEX * v + BYTES_PER_TRIANGLE * f for f, v in zip(tri, vert)]
    working = [ROOT_WORKING_BYTES_PER_TRIANGLE * f + per_ref * r for f, r in zip(tri, refs)]
    if instances is None:
        return int(FIXED_BYTES + mesh[0] + working[0])
    # The mesh trees are built one after another: all are kept, the largest build's work on top.
    kept = sum(m + KEPT_BYTES_PER_REFERENCE * r for m, r in zip(mesh, refs))
    return int(FIXED_BYTES + kept + max(working, default=0) + BYTES_PER_INSTANCE * instances)
