"""Node boxes of a kd-tree as wireframe geometry (numpy only, no bpy: testable anywhere).

Each box is drawn ``0.99 ** depth`` times its size about its own centre, so a child never
coincides with its parent's faces and every level stays visible.
"""

import numpy as np

SHRINK_PER_LEVEL = 0.99

# The 8 corners as bits (x, y, z) of 0..7, and the 12 edges joining corners one bit apart.
_CORNER_BITS = np.array([[(i >> axis) & 1 for axis in range(3)] for i in range(8)], np.float64)
_BOX_EDGES = np.array([(a, a | (1 << axis)) for a in range(8) for axis in range(3)
                       if not a & (1 << axis)], np.int32)


def select_boxes(depth, min_depth, max_depth, leaves_only, leaves):
    """Indices of the nodes to draw; ``leaves`` is the tree's leaf_mask() in the same order."""
    depth = np.asarray(depth)
    keep = (depth >= min_depth) & (depth <= max_depth)
    if leaves_only:
        keep &= np.asarray(leaves, bool)
    return np.flatnonzero(keep)


def shrunk_wire_boxes(lower, upper, depth, shrink=SHRINK_PER_LEVEL):
    """Wireframe geometry of boxes: vertices (8n, 3) float32 and edges (12n, 2) int32."""
    lower = np.asarray(lower, np.float64).reshape(-1, 3)
    upper = np.asarray(upper, np.float64).reshape(-1, 3)
    scale = shrink ** np.asarray(depth, np.float64).reshape(-1, 1)
    centre = 0.5 * (lower + upper)
    half = 0.5 * (upper - lower) * scale
    low = (centre - half).astype(np.float32)
    high = (centre + half).astype(np.float32)
    # Corner i takes each coordinate from the high side where its bit is set: written straight
    # into the float32 result (a million boxes stay a few hundred MB, not twice that in float64).
    corners = np.empty((lower.shape[0], 8, 3), np.float32)
    for axis in range(3):
        bit = _CORNER_BITS[:, axis] > 0
        corners[:, bit, axis] = high[:, axis, None]
        corners[:, ~bit, axis] = low[:, axis, None]
    edges = _BOX_EDGES[None, :, :] + 8 * np.arange(lower.shape[0], dtype=np.int32)[:, None, None]
    return corners.reshape(-1, 3), edges.reshape(-1, 2)
