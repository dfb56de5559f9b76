"""Highlight scene triangles (collisions, the picked face) with an overlay object drawn in front.

The overlay copies the triangles into a kdcast-owned mesh in "kdcast Highlights": the user's
meshes are never modified. Its colour shows in every viewport shading: the overlay's own
material carries it as its viewport display colour (what Solid shading shows with its default
colour type, Material, and what EEVEE renders) and the object carries it as its object colour
(Solid shading's Object colour type). No wireframe on top: Blender draws wires in the theme's
black, which made the highlight read as grey and black instead of its colour.
"""

import bpy
import numpy as np

from . import owned

HIGHLIGHT_COLLECTION = "kdcast Highlights"


def _material(name, color):
    material = bpy.data.materials.new(name)
    material[owned.OWNED_KEY] = True
    material.diffuse_color = color
    material.metallic = 0.0
    material.roughness = 1.0  # matte: Solid shading's highlights would wash the colour out
    return material


def show(scene, name, arrays, triangles, color):
    """Replace the overlay ``name`` by a copy of ``arrays``' triangles ``triangles``."""
    triangles = np.asarray(triangles, np.int64)
    corners = arrays.triangles[triangles]
    used, compact = np.unique(corners, return_inverse=True)
    return show_mesh(scene, name, arrays.vertices[used], compact.reshape(-1, 3), color)


def show_corners(scene, name, corners, color):
    """Replace the overlay ``name`` by triangles given as world-space corners (T, 3, 3)."""
    corners = np.asarray(corners, np.float32).reshape(-1, 3)
    return show_mesh(scene, name, corners, np.arange(len(corners), dtype=np.int32).reshape(-1, 3),
                     color)


def show_mesh(scene, name, vertices, triangles, color):
    """Replace the overlay ``name`` by these world-space vertices and triangles."""
    clear(name)
    if len(triangles) == 0:
        return None
    coll = owned.collection(scene, HIGHLIGHT_COLLECTION)
    obj = owned.mesh_object(coll, name, vertices, triangles=triangles, color=color)
    obj.data.materials.append(_material(name, color))
    obj.show_in_front = True
    obj.hide_select = True
    return obj


def clear(name):
    """Remove the overlay ``name`` with its mesh and material (and the collection once empty)."""
    obj = bpy.data.objects.get(name)
    if obj is not None and obj.get(owned.OWNED_KEY):
        mesh = obj.data
        materials = [m for m in mesh.materials if m is not None] if mesh is not None else []
        bpy.data.objects.remove(obj)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
        for material in materials:
            if material.get(owned.OWNED_KEY) and material.users == 0:
                bpy.data.materials.remove(material)
    coll = bpy.data.collections.get(HIGHLIGHT_COLLECTION)
    if coll is not None and coll.get(owned.OWNED_KEY) and not coll.objects:
        bpy.data.collections.remove(coll)
