"""Select triangle: trace one ray through the kd-tree and select the front-most face.

The ray comes from a click in a 3D Viewport (ray_under_mouse) or from a script. The hit object
becomes active and selected, and its face is selected in the mesh (the only change to user data,
and an explicit one); an overlay highlights the triangle. Used by operators/pick.py.
"""

import bmesh
import bpy
import numpy as np
from bpy_extras import view3d_utils

from . import highlight, scene_tree, session
from .errors import UserError
from .instanced_arrays import InstancedArrays

PICK_OVERLAY = "kdcast Picked Triangle"
PICK_COLOR = (1.0, 0.55, 0.0, 1.0)


def _selection_layer_writable(mesh, name):
    # bpy 5.0.1's from_pydata() leaves ".select_edge" typed INT32_2D, and writing selection
    # into it crashes Blender: leave such a layer alone (the face is still selected).
    attribute = mesh.attributes.get(name) if hasattr(mesh, "attributes") else None
    return attribute is None or attribute.data_type == "BOOLEAN"


def select_polygon(obj, polygon):
    """Make ``polygon`` the only selected (and active) face of the mesh object ``obj``."""
    mesh = obj.data
    if obj.mode == "EDIT":
        bm = bmesh.from_edit_mesh(mesh)
        bm.faces.ensure_lookup_table()
        for face in bm.faces:
            face.select_set(False)
        face = bm.faces[polygon]
        face.select_set(True)
        bm.faces.active = face
        bm.select_flush_mode()
        bmesh.update_edit_mesh(mesh)
        return
    polygon_select = np.zeros(len(mesh.polygons), bool)
    polygon_select[polygon] = True
    vertex_select = np.zeros(len(mesh.vertices), bool)
    vertex_select[list(mesh.polygons[polygon].vertices)] = True
    edge_vertices = np.empty(len(mesh.edges) * 2, np.int32)
    mesh.edges.foreach_get("vertices", edge_vertices)
    edge_select = vertex_select[edge_vertices.reshape(-1, 2)].all(axis=1)
    for items, layer, flags in ((mesh.polygons, ".select_poly", polygon_select),
                                (mesh.vertices, ".select_vert", vertex_select),
                                (mesh.edges, ".select_edge", edge_select)):
        if _selection_layer_writable(mesh, layer):
            items.foreach_set("select", flags)
    mesh.polygons.active = polygon
    mesh.update()


def _make_active(view_layer, obj):
    for other in view_layer.objects:
        if other.select_get(view_layer=view_layer) and other is not obj:
            other.select_set(False, view_layer=view_layer)
    obj.select_set(True, view_layer=view_layer)
    view_layer.objects.active = obj


def pick(context, origin, direction):
    """Trace the ray; select and highlight what it hits. Returns the pick dict or None."""
    direction = np.asarray(direction, np.float64)
    length = float(np.linalg.norm(direction))
    if not np.isfinite(length) or length == 0.0:
        raise UserError("The ray direction has zero length: give a direction, or click in a "
                        "3D Viewport")
    origin = np.asarray(origin, np.float64)
    state = scene_tree.current(context)
    hits = state.tree.intersect(origin[None, :], (direction / length)[None, :])
    if int(hits.triangle[0]) < 0:
        state.last_pick = None
        highlight.clear(PICK_OVERLAY)
        return None
    arrays = state.arrays
    instance = None
    if isinstance(arrays, InstancedArrays):  # a two-level tree: the hit names its instance
        exported, polygon, mesh_triangle, instance = arrays.locate(hits.instance[0],
                                                                  hits.triangle[0])
        triangle = exported.first_triangle + mesh_triangle  # as in the flattened scene
        highlight.show_corners(context.scene, PICK_OVERLAY,
                               arrays.world_triangles(instance, [mesh_triangle]), PICK_COLOR)
    else:
        triangle = int(hits.triangle[0])
        exported, polygon = arrays.locate(triangle)
        highlight.show(context.scene, PICK_OVERLAY, arrays, [triangle], PICK_COLOR)
    distance = float(hits.t[0])
    # Instances cannot be selected themselves: their instancer (e.g. the collection empty) can.
    target = bpy.data.objects.get(exported.instancer or exported.name)
    face_selected = False
    if target is not None and (context.mode == "OBJECT" or target.mode == "EDIT"):
        if context.mode == "OBJECT":
            _make_active(context.view_layer, target)
        # Modifiers that change topology make evaluated polygons differ from the mesh's.
        if (not exported.is_instance and target.type == "MESH"
                and len(target.data.polygons) == exported.polygon_count):
            select_polygon(target, polygon)
            face_selected = True
            # The selection flags count as a geometry update: not a change of the scene.
            state.own_updates.add(target.name)
    state.last_pick = dict(object=exported.name, instancer=exported.instancer, polygon=polygon,
                           triangle=triangle, instance=instance, distance=distance,
                           point=(origin + direction / length * distance).tolist(),
                           face_selected=face_selected)
    return state.last_pick


def clear():
    """Remove the picked triangle's highlight and forget the pick (the selection stays)."""
    highlight.clear(PICK_OVERLAY)
    session.state().last_pick = None


def ray_under_mouse(region, region_3d, x, y):
    coord = (x, y)
    origin = view3d_utils.region_2d_to_origin_3d(region, region_3d, coord)
    direction = view3d_utils.region_2d_to_vector_3d(region, region_3d, coord)
    return tuple(origin), tuple(direction)


def viewport_under(screen, x, y):
    """(region, RegionView3D) of the 3D Viewport's main region at window coordinates x, y, where
    the viewport itself shows; (None, None) over anything else. The sidebar, the toolbar and the
    headers overlap the main region (Region Overlap): a click on them is not a click into the
    scene."""
    for area in screen.areas:
        if area.type != "VIEW_3D" or not _inside(area, x, y):
            continue
        main = next((r for r in area.regions if r.type == "WINDOW" and _inside(r, x, y)), None)
        if main is None:
            return None, None
        if any(r.type != "WINDOW" and r.width > 1 and r.height > 1 and _inside(r, x, y)
               for r in area.regions):
            return None, None
        return main, main.data
    return None, None


def _inside(rect, x, y):
    return rect.x <= x < rect.x + rect.width and rect.y <= y < rect.y + rect.height
