"""Objects kdcast creates for display (boxes, highlights): in kdcast's own collections, tagged,
never rendered, never exported, removed with their meshes."""

import bpy
import numpy as np

from . import bulk

# Custom property on every datablock kdcast creates (objects, meshes, collections, the preview
# image): the export skips such objects, and only tagged data is ever removed.
OWNED_KEY = "kdcast_owned"


def is_owned(datablock):
    """True for data kdcast created (boxes, highlights, the preview image)."""
    return bool(datablock.get(OWNED_KEY)) if datablock is not None else False


def collection(scene, name):
    """The kdcast collection ``name``, created and linked to the scene when missing."""
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
        coll[OWNED_KEY] = True
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def mesh_object(coll, name, vertices, edges=None, triangles=None, color=(1.0, 1.0, 1.0, 1.0)):
    """A new mesh object in ``coll`` built with foreach_set from numpy arrays."""
    mesh = bpy.data.meshes.new(name)
    vertices = np.asarray(vertices, np.float32).reshape(-1, 3)
    mesh.vertices.add(len(vertices))
    bulk.write_positions(mesh, vertices)
    if edges is not None and len(edges):
        edges = np.asarray(edges, np.int32).reshape(-1, 2)
        mesh.edges.add(len(edges))
        bulk.write_edges(mesh, edges)
    if triangles is not None and len(triangles):
        triangles = np.asarray(triangles, np.int32).reshape(-1, 3)
        count = len(triangles)
        mesh.loops.add(3 * count)
        mesh.loops.foreach_set("vertex_index", triangles.ravel())
        mesh.polygons.add(count)
        mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * count, 3, dtype=np.int32))
        try:  # needed before 4.0, derived from loop_start (read-only) in later versions
            mesh.polygons.foreach_set("loop_total", np.full(count, 3, np.int32))
        except (AttributeError, TypeError):
            pass
    # Blender 3.4 draws a face-less edge only when it carries the "loose" flag (4.x derives it).
    mesh.update(calc_edges=triangles is not None,
                calc_edges_loose=edges is not None and triangles is None)
    mesh[OWNED_KEY] = True
    obj = bpy.data.objects.new(name, mesh)
    obj[OWNED_KEY] = True
    obj.color = color
    obj.hide_render = True
    coll.objects.link(obj)
    return obj


def remove_collection(name):
    """Remove the kdcast collection ``name`` with its objects and their meshes; count objects."""
    coll = bpy.data.collections.get(name)
    if coll is None or not is_owned(coll):
        return 0
    removed = 0
    for obj in list(coll.objects):
        if not is_owned(obj):
            continue  # something the user put there: leave it alone
        mesh = obj.data
        bpy.data.objects.remove(obj)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
        removed += 1
    if not coll.objects and not coll.children:
        bpy.data.collections.remove(coll)
    return removed
