"""Collision detection: every scene triangle touching the active object (kdcast.collide).

The active object's triangles are the query; the tree holds the whole scene and the query
object's own triangles are excluded, so when only the active object moved the existing tree is
still right for everything else and is reused. Hits are shown by an overlay object in
"kdcast Highlights"; live mode re-runs the test from a depsgraph handler.
Used by operators/collide.py, the panel (summary) and the Live setting (set_live).
"""

import time
import traceback
from dataclasses import dataclass

import bpy
import numpy as np

from . import build_params, highlight, native, scene_tree, session
from .errors import UserError
from .export import MESH_LIKE_TYPES, updated_objects
from .instanced_arrays import InstancedArrays
from .owned import is_owned

COLLISION_OVERLAY = "kdcast Collisions"
COLLISION_COLOR = (1.0, 0.1, 0.1, 1.0)


@dataclass
class SceneContext:
    """The parts of bpy.context the detection uses, for handlers that only get scene+depsgraph."""
    scene: object
    view_layer: object
    depsgraph: object

    def evaluated_depsgraph_get(self):
        return self.depsgraph


def detect(context, obj):
    """Find the scene triangles touching ``obj``; highlight them; return the result dict."""
    if obj is None:
        raise UserError("No active object: make the object to test (e.g. a moving sphere) active")
    if obj.type not in MESH_LIKE_TYPES:
        raise UserError("The active object '{}' is a {}, not a mesh: collision detection needs "
                        "triangles".format(obj.name, obj.type.lower()))
    kdcast = native.require("collide")
    start = time.perf_counter()
    arrays = scene_tree.export(context)
    if isinstance(arrays, InstancedArrays):
        return _detect_in_instances(context, obj, kdcast, arrays, start)
    own = arrays.triangles_of(obj.name)
    if own.size == 0:
        raise UserError("The active object '{}' has no visible triangles (hidden, non-render, "
                        "or no faces)".format(obj.name))
    state = scene_tree.current_without(context, arrays, obj.name)
    used, compact = np.unique(arrays.triangles[own], return_inverse=True)
    hits = kdcast.collide(state.tree, arrays.vertices[used], compact.reshape(-1, 3),
                          exclude=state.arrays.triangles_of(obj.name),
                          threads=build_params.threads(context.scene.kdcast))
    hits = np.asarray(hits, np.int64)
    highlight.show(context.scene, COLLISION_OVERLAY, state.arrays, hits, COLLISION_COLOR)
    state.last_collision = dict(object=obj.name, count=int(hits.size),
                                triangles=hits.astype(np.int32),
                                **touched_objects(state.arrays, hits),
                                seconds=time.perf_counter() - start)
    return state.last_collision


def _detect_in_instances(context, obj, kdcast, arrays, start):
    """detect() on a two-level tree: the query, mapped into each instance whose world box it
    reaches, against that instance's mesh tree (touching is kept by an affine map); the active
    object's own instances are left out."""
    own = [i for i, o in enumerate(arrays.objects) if o.name == obj.name and not o.is_instance]
    if not own:
        raise UserError("The active object '{}' has no visible triangles (hidden, non-render, "
                        "or no faces)".format(obj.name))
    state = scene_tree.current(context, arrays=arrays)
    query = np.concatenate([arrays.world_triangles(i, np.arange(len(
        arrays.meshes[arrays.instance_mesh[i]].triangles))) for i in own]).reshape(-1, 3)
    query_triangles = np.arange(len(query), dtype=np.int32).reshape(-1, 3)
    lower, upper = (np.asarray(b) for b in state.tree.world_boxes())
    native = arrays.native
    reach = np.all(lower <= query.max(axis=0), axis=1) & np.all(upper >= query.min(axis=0), axis=1)
    reach &= ~np.isin(native.instance_source, own)
    matrices = arrays.native_matrices()
    threads = build_params.threads(context.scene.kdcast)
    found = []  # (instance, mesh triangles)
    for n in np.flatnonzero(reach):  # once per instance near the query, never per triangle
        inverse = np.linalg.inv(matrices[n])
        local = (query.astype(np.float64) @ inverse[:3, :3].T + inverse[:3, 3]).astype(np.float32)
        part = int(native.instance_part[n])
        hits = np.asarray(kdcast.collide(state.tree.meshes[part], local, query_triangles,
                                         threads=threads), np.int64)
        if hits.size:
            subset = native.part_triangles[part]
            found.append((int(native.instance_source[n]), hits if subset is None else subset[hits]))
    per_object, polygons, triangles, corners = {}, {}, [], []
    for source, mesh_triangles in found:
        exported = arrays.objects[source]
        label = exported.instancer or exported.name
        mesh = arrays.meshes[arrays.instance_mesh[source]]
        per_object[label] = per_object.get(label, 0) + int(mesh_triangles.size)
        polygons.setdefault(label, set()).update(mesh.polygons[mesh_triangles].tolist())
        triangles.append(exported.first_triangle + mesh_triangles)
        corners.append(arrays.world_triangles(source, mesh_triangles))
    hits = np.sort(np.concatenate(triangles)) if triangles else np.zeros(0, np.int64)
    highlight.show_corners(context.scene, COLLISION_OVERLAY,
                           np.concatenate(corners) if corners else np.zeros((0, 3, 3)),
                           COLLISION_COLOR)
    state.last_collision = dict(object=obj.name, count=int(hits.size),
                                triangles=hits.astype(np.int32), objects=per_object,
                                polygons={k: sorted(v) for k, v in polygons.items()},
                                seconds=time.perf_counter() - start)
    return state.last_collision


def touched_objects(arrays, hits):
    """{'objects': {label: triangle count}, 'polygons': {label: sorted polygon indices}} of the
    hit triangles, per object (an instance counts under its instancer)."""
    per_object, polygons = {}, {}
    hit_objects = arrays.triangle_object[hits]
    for index in np.unique(hit_objects):  # once per touched object, never per triangle
        exported = arrays.objects[index]
        label = exported.instancer or exported.name
        mine = hits[hit_objects == index]
        per_object[label] = per_object.get(label, 0) + int(mine.size)
        polygons.setdefault(label, set()).update(arrays.triangle_polygon[mine].tolist())
    return dict(objects=per_object, polygons={k: sorted(v) for k, v in polygons.items()})


def summary(result):
    """One line for the panel and the Info report."""
    if result["count"] == 0:
        return "'{}' touches nothing".format(result["object"])
    parts = ", ".join("{}: {}".format(k, v) for k, v in sorted(result["objects"].items()))
    return "'{}' touches {} triangle(s) ({})".format(result["object"], result["count"], parts)


def clear():
    """Remove the highlight and forget the last result."""
    highlight.clear(COLLISION_OVERLAY)
    session.state().last_collision = None


# ----------------------------------------------------------------------------------------------
# Live mode

_busy = False


@bpy.app.handlers.persistent
def _on_depsgraph_update(scene, depsgraph=None):
    global _busy
    if _busy or depsgraph is None or not scene.kdcast.collision_live:
        return
    view_layer = depsgraph.view_layer
    active = view_layer.objects.active
    # Our own overlay changing must not trigger another round (it would loop forever).
    if active is None or is_owned(active) or active.type not in MESH_LIKE_TYPES \
            or not updated_objects(depsgraph):
        return
    _busy = True
    try:
        detect(SceneContext(scene, view_layer, depsgraph), active)
    except Exception as exc:  # a handler must never raise into Blender
        if not isinstance(exc, (UserError, native.NativeUnavailable, ValueError)):
            traceback.print_exc()
        session.state().last_collision = dict(object=active.name, count=0, error=str(exc),
                                              objects={}, polygons={})
    finally:
        _busy = False


def set_live(enabled):
    """Add or remove the live-collision handler (idempotent)."""
    handlers = bpy.app.handlers.depsgraph_update_post
    if enabled and _on_depsgraph_update not in handlers:
        handlers.append(_on_depsgraph_update)
    elif not enabled and _on_depsgraph_update in handlers:
        handlers.remove(_on_depsgraph_update)


def is_live():
    return _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post


@bpy.app.handlers.persistent
def _on_load_post(*_args):
    # Live mode is saved in the file: follow the loaded scenes' setting.
    set_live(any(scene.kdcast.collision_live for scene in bpy.data.scenes))


def register():
    if _on_load_post not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(_on_load_post)


def unregister():
    set_live(False)
    if _on_load_post in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_on_load_post)
