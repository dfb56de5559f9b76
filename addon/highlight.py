"""Highlight scene triangles (collisions, the picked face) with an overlay object drawn in front.

The overlay copies the triangles into a kdcast-owned mesh in "kdcast Highlights": the user's
meshes are never modified.
"""

import bpy
import numpy as np

from . import owned

HIGHLIGHT_COLLECTION = "kdcast Highlights"


def show(scene, name, arrays, triangles, color):
    """Replace the overlay ``name`` by a copy of ``arrays``' triangles ``triangles``."""
    clear(name)
    triangles = np.asarray(triangles, np.int64)
    if triangles.size == 0:
        return None
    corners = arrays.triangles[triangles]
    used, compact = np.unique(corners, return_inverse=True)
    coll = owned.collection(scene, HIGHLIGHT_COLLECTION)
    obj = owned.mesh_object(coll, name, arrays.vertices[used],
                            triangles=compact.reshape(-1, 3), color=color)
    obj.show_in_front = True
    obj.show_wire = True
    obj.hide_select = True
    return obj


def clear(name):
    """Remove the overlay ``name`` (and the collection once it is empty)."""
    obj = bpy.data.objects.get(name)
    if obj is not None and obj.get(owned.OWNED_KEY):
        mesh = obj.data
        bpy.data.objects.remove(obj)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
    coll = bpy.data.collections.get(HIGHLIGHT_COLLECTION)
    if coll is not None and coll.get(owned.OWNED_KEY) and not coll.objects:
        bpy.data.collections.remove(coll)
