"""Bulk copies between numpy and mesh data, through Blender's fastest path.

Since Blender 3.5/4.0 positions and edges are generic attributes: plain arrays whose
foreach_get/foreach_set run 10-50x faster than the per-item RNA path (``vertices`` "co",
``edges`` "vertices"), which Blender 3.4 still needs.
"""

import numpy as np


def _attribute(mesh, name, data_type, count):
    attributes = getattr(mesh, "attributes", None)
    attribute = attributes.get(name) if attributes is not None else None
    if attribute is not None and attribute.data_type == data_type and len(attribute.data) == count:
        return attribute
    return None


def read_positions(mesh, out):
    """Vertex positions into ``out`` (float32, 3 * V)."""
    attribute = _attribute(mesh, "position", "FLOAT_VECTOR", len(mesh.vertices))
    if attribute is not None:
        attribute.data.foreach_get("vector", out)
    else:
        mesh.vertices.foreach_get("co", out)
    return out


def write_positions(mesh, values):
    attribute = _attribute(mesh, "position", "FLOAT_VECTOR", len(mesh.vertices))
    if attribute is not None:
        attribute.data.foreach_set("vector", values.ravel())
    else:
        mesh.vertices.foreach_set("co", values.ravel())


def write_edges(mesh, values):
    attribute = _attribute(mesh, ".edge_verts", "INT32_2D", len(mesh.edges))
    if attribute is not None:
        attribute.data.foreach_set("value", values.ravel())
    else:  # 3.4's MEdge holds unsigned ints: a matching buffer takes the raw path (20x faster)
        mesh.edges.foreach_set("vertices", np.ascontiguousarray(values, np.uint32).ravel())


def read_edges(mesh):
    """Edge vertex pairs (E, 2), in the type of the fast path (int32 3.5+, uint32 3.4)."""
    attribute = _attribute(mesh, ".edge_verts", "INT32_2D", len(mesh.edges))
    if attribute is not None:
        out = np.empty(2 * len(mesh.edges), np.int32)
        attribute.data.foreach_get("value", out)
    else:
        out = np.empty(2 * len(mesh.edges), np.uint32)
        mesh.edges.foreach_get("vertices", out)
    return out.reshape(-1, 2)
