"""How the "kdcast Boxes" meshes show in the 3D Viewport: each tree level in its depth colour.

The boxes are mesh objects made of face-less edges, one object per tree depth (the Outliner
hides levels, the file keeps them). Blender 3.4 draws such an edge only when it carries the
"loose" flag, and in Solid shading it draws every loose edge in the theme's wire colour (black),
whatever the object's colour. So the meshes get their loose flags when they are made
(``owned.mesh_object``), and a draw handler paints the edges of every visible box object again in
the object's own colour (its depth colour, ``Object.color``) in every shading mode, with the
viewport's depth test (none in X-ray, where Blender's wires show through too), above Blender's
lines. The GPU batches are built from the meshes on first draw and kept while the meshes live.
"""

import bpy
import numpy as np

from . import bulk
from .boxes import BOXES_COLLECTION
from .owned import OWNED_KEY

_handler = None
_batches = {}   # (mesh pointer, name, vertex count, edge count) -> GPUBatch
_shader = None


def _mesh_key(mesh):
    return (mesh.as_pointer(), mesh.name, len(mesh.vertices), len(mesh.edges))


def _batch(mesh):
    key = _mesh_key(mesh)
    batch = _batches.get(key)
    if batch is None:
        from gpu_extras.batch import batch_for_shader
        positions = bulk.read_positions(mesh, np.empty(3 * len(mesh.vertices), np.float32))
        batch = batch_for_shader(_shader, "LINES", {"pos": positions.reshape(-1, 3)},
                                 indices=bulk.read_edges(mesh))
        _batches[key] = batch
    return key, batch


def _visible_box_objects(context):
    coll = bpy.data.collections.get(BOXES_COLLECTION)
    if coll is None or not coll.get(OWNED_KEY):
        return []
    space, view_layer = context.space_data, context.view_layer
    return [obj for obj in coll.all_objects
            if obj.type == "MESH" and obj.get(OWNED_KEY) and len(obj.data.edges)
            and obj.visible_get(view_layer=view_layer, viewport=space)]


def _draw():
    global _shader
    context = bpy.context
    space = context.space_data
    if space is None or not space.overlay.show_overlays:
        return  # Blender's own wires are overlays too: both go with the Overlays toggle
    objects = _visible_box_objects(context)
    if not objects:
        if _batches and bpy.data.collections.get(BOXES_COLLECTION) is None:
            _batches.clear()  # the boxes were cleared: let their GPU memory go
        return
    import gpu
    if _shader is None:
        _shader = gpu.shader.from_builtin("3D_UNIFORM_COLOR" if bpy.app.version < (4, 0, 0)
                                          else "UNIFORM_COLOR")
    shading = space.shading
    xray = shading.show_xray_wireframe if shading.type == "WIREFRAME" else shading.show_xray
    gpu.state.depth_test_set("NONE" if xray else "LESS_EQUAL")
    gpu.state.depth_mask_set(False)
    gpu.state.line_width_set(2.0 * max(1.0, context.preferences.system.pixel_size))
    _shader.bind()
    for obj in objects:
        _, batch = _batch(obj.data)
        with gpu.matrix.push_pop():
            gpu.matrix.multiply_matrix(obj.matrix_world)
            _shader.uniform_float("color", tuple(obj.color[:3]) + (1.0,))
            batch.draw(_shader)
    gpu.state.line_width_set(1.0)
    gpu.state.depth_test_set("NONE")
    # Drop the batches of meshes that are gone (replaced by a new Show Bounding Boxes).
    live = {_mesh_key(obj.data) for obj in bpy.data.collections[BOXES_COLLECTION].all_objects
            if obj.type == "MESH"}
    for key in [k for k in _batches if k not in live]:
        del _batches[key]


def register():
    global _handler
    if _handler is None:
        _handler = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def unregister():
    global _handler, _shader
    if _handler is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handler, "WINDOW")
        _handler = None
    _batches.clear()
    _shader = None
