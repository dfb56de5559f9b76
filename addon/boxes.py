"""The kd-tree's node boxes as wireframes in the "kdcast Boxes" collection: one mesh object per
tree depth (so the Outliner can hide levels), built with foreach_set from tree_boxes.py's
geometry. Used by operators/boxes.py.
"""

import colorsys

import numpy as np

from . import owned
from .errors import UserError
from .tree_boxes import select_boxes, shrunk_wire_boxes

BOXES_COLLECTION = "kdcast Boxes"
# Beyond this many boxes the viewport crawls; ask for a narrower depth range instead.
MAX_BOXES = 2_000_000


def depth_color(depth, max_depth):
    """Root red through the spectrum to the deepest level blue."""
    hue = 0.66 * depth / max(max_depth, 1)
    return (*colorsys.hsv_to_rgb(hue, 0.9, 1.0), 1.0)


def boxes_object_name(depth):
    return "{} d{:02d}".format(BOXES_COLLECTION, depth)


def check_depths(min_depth, max_depth):
    if min_depth > max_depth:
        raise UserError("Min Depth ({}) is larger than Max Depth ({})".format(min_depth, max_depth))


def show(scene, trees, min_depth, max_depth, leaves_only):
    """Replace the drawn boxes by the nodes at depths min_depth..max_depth of every tree in
    ``trees``, pairs (tree, matrix); count them. ``matrix`` (4 x 4, or None for world space):
    where an instance's mesh tree stands (its boxes are in object space). The trees' nodes of one
    depth share that depth's object and colour."""
    check_depths(min_depth, max_depth)
    levels = {}  # depth -> [(lower, upper) of the chosen nodes, world space], over the trees
    total, deepest = 0, 0
    for tree, matrix in trees:
        lower, upper, depth = tree.boxes()
        depth = np.asarray(depth)
        chosen = select_boxes(depth, min_depth, max_depth, leaves_only, tree.leaf_mask())
        total += len(chosen)
        if total > MAX_BOXES:
            raise UserError("{} boxes are too many to draw (limit {}): narrow the depth range or "
                            "draw leaves only".format(total, MAX_BOXES))
        if len(depth):
            deepest = max(deepest, int(depth.max()))
        for level in np.unique(depth[chosen]):
            nodes = chosen[depth[chosen] == level]
            levels.setdefault(int(level), []).append((lower[nodes], upper[nodes], matrix))
    owned.remove_collection(BOXES_COLLECTION)
    if total == 0:
        return 0
    coll = owned.collection(scene, BOXES_COLLECTION)
    for level in sorted(levels):
        parts = [_wire(lower, upper, level, matrix) for lower, upper, matrix in levels[level]]
        offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
        vertices = np.concatenate([v for v, _ in parts])
        edges = np.concatenate([e + offset for (_, e), offset in zip(parts, offsets)])
        obj = owned.mesh_object(coll, boxes_object_name(level), vertices, edges=edges,
                                color=depth_color(level, deepest))
        obj.hide_select = True  # clicks go to the scene, not the wireframes
        obj["kdcast_depth"] = level
    return total


def _wire(lower, upper, level, matrix):
    """Wireframe (vertices, edges) of boxes of one depth, moved by ``matrix`` when given."""
    vertices, edges = shrunk_wire_boxes(lower, upper, np.full(len(lower), level))
    if matrix is not None:
        m = np.asarray(matrix, np.float64)
        vertices = (np.asarray(vertices, np.float64) @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
    return vertices, edges


def clear():
    """Remove the boxes (the collection and its meshes); count the objects removed."""
    return owned.remove_collection(BOXES_COLLECTION)
