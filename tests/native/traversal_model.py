"""A Python re-traversal of a kdcast.KdTree that counts what each ray does, to check the native
counters (stats=True) against.

It walks the tree's own nodes (``tree.nodes()``, ``tree.leaf_triangles()``, ``tree.bounds``) with
the single-ray traversal of kdtree.hpp, step by step and in float32 (numpy float32 scalars round
every operation as the C++ does, which is built without FMA contraction), so it takes the same
branch at every node. What a leaf's triangle test answers comes from kdcast itself: each triangle
on its own in a BruteForce gives the hit distance of the very test the tree runs, and whether a
hit counts only needs that distance against the interval.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import kdcast

F32 = np.float32
RELATIVE_SLACK = F32(1e-6)  # KdTree::relative_slack<float>()


@dataclass
class Counts:
    nodes: int = 0
    leaves: int = 0
    tests: int = 0


def triangle_distances(vertices, triangles, origins, directions, t_min=0.0, t_max=np.inf):
    """(R, F) float32: where each triangle alone is hit by each ray in [t_min, t_max] (inf: not),
    by the tree's watertight test (a one-triangle BruteForce runs the same test)."""
    triangles = np.asarray(triangles)
    distances = np.full((len(origins), len(triangles)), np.inf, np.float32)
    for i in range(len(triangles)):
        hits = kdcast.BruteForce(vertices, triangles[i:i + 1]).intersect(origins, directions, t_min=t_min,
                                                                          t_max=t_max)
        hit = np.asarray(hits.triangle) >= 0
        distances[hit, i] = np.asarray(hits.t)[hit]
    return distances


class TreeModel:
    """The tree's layout, read once: nodes in boxes() order and the root box."""

    def __init__(self, tree):
        layout = tree.nodes()
        self.axis = [int(a) for a in layout["axis"]]
        self.split = [F32(s) for s in layout["split"]]
        self.below = [int(b) for b in layout["below"]]
        self.above = [int(a) for a in layout["above"]]
        self.leaf_triangles = [None if t is None else [int(i) for i in t] for t in tree.leaf_triangles()]
        lower, upper = tree.bounds
        self.lower = [F32(x) for x in lower]
        self.upper = [F32(x) for x in upper]
        self.extent = F32(max(max(abs(x) for x in self.lower), max(abs(x) for x in self.upper)))

    def count(self, origin, direction, t_min, t_max, distances, any_hit):
        """Counts of one ray; distances: its (F,) row of triangle_distances."""
        counts = Counts()
        if not self.axis:
            return counts
        o = [F32(x) for x in origin]
        d = [F32(x) for x in direction]
        tmin, tmax = F32(t_min), F32(t_max)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inverse = [F32(1) / x for x in d]
            error = [F32(0) if d[a] == 0 else RELATIVE_SLACK * (self.extent + abs(o[a])) * abs(inverse[a])
                     for a in range(3)]
            # KdTree::clip_to_bounds
            t0, t1 = tmin, tmax
            for a in range(3):
                tn = (self.lower[a] - o[a]) * inverse[a]
                tf = (self.upper[a] - o[a]) * inverse[a]
                if tn > tf:
                    tn, tf = tf, tn
                if tn > t0:
                    t0 = tn
                if tf < t1:
                    t1 = tf
            if t0 == np.inf or t1 == -np.inf:  # parallel to a slab, outside it
                return counts
            slack = RELATIVE_SLACK * max(abs(t0), abs(t1)) + max(error)
            t0 = max(tmin, t0 - slack)
            t1 = min(tmax, t1 + slack)
            if not t0 <= t1:
                return counts
            return self._walk(o, d, inverse, error, t0, t1, tmax, distances, any_hit, counts)

    def _walk(self, o, d, inverse, error, t0, t1, tmax, distances, any_hit, counts):
        # KdTree::traverse, branch for branch.
        todo = []
        closest, found = tmax, False
        node = 0
        while True:
            axis = self.axis[node]
            if axis >= 0:
                counts.nodes += 1
                split = self.split[node]
                below, above = self.below[node], self.above[node]
                if d[axis] == 0:
                    if o[axis] < split:
                        node = below
                    elif o[axis] > split:
                        node = above
                    else:
                        todo.append((above, t0, t1))
                        node = below
                    continue
                t_plane = (split - o[axis]) * inverse[axis]
                first, second = (below, above) if d[axis] > 0 else (above, below)
                slack = RELATIVE_SLACK * abs(t_plane) + error[axis]
                if t_plane > t1 + slack:
                    node = first
                elif t_plane < t0 - slack:
                    node = second
                else:
                    todo.append((second, max(t0, t_plane - slack), t1))
                    node = first
                    t1 = min(t1, t_plane + slack)
                continue
            counts.leaves += 1
            triangles = self.leaf_triangles[node]
            for i, triangle in enumerate(triangles):
                t = distances[triangle]
                if t <= closest and t != np.inf:  # inf: no hit (a hit's t is finite)
                    if any_hit:
                        counts.tests += i + 1
                        return counts
                    closest, found = F32(t), True
            counts.tests += len(triangles)
            resume = False
            while not resume and todo:
                node, t0, t1 = todo.pop()
                resume = any_hit or not found or not closest < t0
            if not resume:
                return counts


def model_counts(tree, vertices, triangles, origins, directions, t_min=0.0, t_max=np.inf, any_hit=False):
    """(nodes, leaves, tests) arrays of the model over a batch of rays (scalar t_min / t_max)."""
    model = TreeModel(tree)
    distances = triangle_distances(vertices, triangles, origins, directions, t_min, t_max)
    out = np.zeros((3, len(origins)), np.int64)
    for r in range(len(origins)):
        c = model.count(origins[r], directions[r], t_min, t_max, distances[r], any_hit)
        out[:, r] = c.nodes, c.leaves, c.tests
    return out
