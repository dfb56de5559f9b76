"""The session's kd-tree of the scene: exported from the depsgraph, rebuilt only when stale.

``current(context)`` is what the operators call before they trace: the export is cheap (numpy
copies), and the tree is rebuilt only when the scene, the geometry or the build settings differ
from the last build (tree_build.stale_reason says which).
"""

import time

from . import build_params, memory_guard, native, session
from .errors import UserError
from .export import count_instances, export_instanced, rendered_objects
from .tree_build import TreeBuild, fits_all_but, only_moved, stale_reason

NO_TRIANGLES = ("the scene has no visible mesh triangles (hidden, non-render and kdcast's own "
                "objects are left out): add a mesh or show one")


def export(context, *, smooth_normals=False, flat=False):
    """The scene as a render of the context's view layer would see it: InstancedArrays when the
    Instancing setting is Auto and some geometry repeats, else (or with ``flat``) world-space
    SceneArrays."""
    start = time.perf_counter()
    depsgraph = context.evaluated_depsgraph_get()
    counted = guard_memory(depsgraph, context.scene.kdcast, smooth_normals, flat)
    arrays = export_instanced(depsgraph, smooth_normals=smooth_normals)
    if flat or context.scene.kdcast.instancing == "OFF" or not arrays.repeats:
        arrays = arrays.flatten()
    arrays.seconds = time.perf_counter() - start
    arrays.counted = counted  # what the guard let through (the session's tree remembers it)
    return arrays


def guard_memory(depsgraph, settings, smooth_normals, flat=False):
    """Refuse (UserError) an export and build whose estimated peak memory exceeds the memory
    available, before anything is copied: the GB needed and free, and the remedy. A scene of
    the same counts as the session's tree passed already (its build may not be needed at all):
    not asked again. Returns what was counted (a key)."""
    kdcast = native.load()
    if kdcast is None or not hasattr(kdcast, "estimate_build_memory"):
        return None
    counts = count_instances(depsgraph)
    threads = build_params.threads(settings)
    key = (tuple(counts.mesh_triangles), tuple(counts.instance_mesh), smooth_normals,
           flat or settings.instancing == "OFF")
    state = session.state()
    if state.tree is not None and state.counted == key:
        return key

    def instanced_bytes():
        return memory_guard.instanced_memory_bytes(
            kdcast, counts.mesh_triangles, counts.mesh_vertices, counts.instances,
            smooth_normals=smooth_normals, threads=threads)

    instanced = counts.repeats and not flat and settings.instancing != "OFF"
    try:
        memory_guard.check(kdcast, counts.triangles, counts.vertices,
                           smooth_normals=smooth_normals, threads=threads,
                           needed=instanced_bytes() if instanced else None)
    except memory_guard.MemoryGuardError as exc:
        hint = ""
        if counts.repeats and not instanced and not flat:
            hint = " (with Instancing Auto this scene would need about {})".format(
                memory_guard.size_text(instanced_bytes()))
        raise UserError("Cannot build the kd-tree: {}{}".format(exc, hint)) from exc
    return key


def export_to_build(context):
    """The scene's arrays for Build Tree; a clear error when there is nothing to build."""
    native.require("tree")  # before the export: a missing module is the first thing to say
    ensure_idle()
    arrays = export(context, smooth_normals=context.scene.kdcast.smooth_normals)
    if arrays.triangle_count == 0:
        raise UserError("Nothing to build: " + NO_TRIANGLES)
    return arrays


def prepare_build(context, arrays):
    """A TreeBuild of ``arrays`` with the scene's build settings (run it anywhere); it also
    remembers which objects the scene rendered, so that later additions and deletions show."""
    kdcast = native.require("tree")
    settings = context.scene.kdcast
    build = TreeBuild(kdcast, arrays, build_params.kdtree_arguments(settings), context.scene.name)
    build.scene_objects = rendered_objects(context.view_layer)
    state = session.state()
    if only_moved(state, context.scene.name, build_params.tree_key(settings), arrays):
        build.moved_tree = state.tree
    return build


def adopt(build, tree, seconds, view_layer=None):
    """Make a finished build the session's tree (on the main thread); the session. A build
    that ran in the background is out of date at once if the scene changed meanwhile."""
    state = build.store(session.state(), tree, seconds)
    state.scene_objects = build.scene_objects
    state.mark_current()
    changed, state.changed_while_building = state.changed_while_building, None
    if view_layer is not None and rendered_objects(view_layer) != build.scene_objects:
        changed = "objects were added, deleted or hidden during the build"
    state.out_of_date = changed
    return state


def ensure_idle():
    """Refuse to trace or build while a Build Tree runs in the background."""
    if session.state().build_progress is not None:
        raise UserError("A kd-tree build is running: wait for it to finish, or press Esc to "
                        "cancel it")


def rebuild(context, arrays):
    """Build the tree over ``arrays`` now, on this thread, and make it the session's."""
    ensure_idle()
    return run_here(context, prepare_build(context, arrays))


def run_here(context, build):
    """Run a prepared build on this thread and make its tree the session's."""
    # The build runs natively with the GIL released; the callback (on this, Blender's main
    # thread) drives the cursor progress indicator so a long build is never silent.
    # (Live collision handlers pass a scene-only context without a window manager.)
    wm = getattr(context, "window_manager", None)
    if wm is None:
        tree, seconds = build.run()
    else:
        wm.progress_begin(0.0, 1.0)
        try:
            tree, seconds = build.run(progress=lambda fraction: wm.progress_update(fraction) or True)
        finally:
            wm.progress_end()
    return adopt(build, tree, seconds)


def pending_build(context, *, smooth_normals=False, require_triangles=True,
                  nothing="Nothing to trace", arrays=None):
    """Export the scene; the TreeBuild to run first when the session's tree is stale, else None
    (the tree fits the scene, and the session now holds this export). Without triangles (and
    ``require_triangles``) the error starts with ``nothing``, what the caller could not do.
    ``arrays``: the scene already exported."""
    native.require("tree")
    ensure_idle()
    if arrays is None:
        arrays = export(context, smooth_normals=smooth_normals)
    if require_triangles and arrays.triangle_count == 0:
        raise UserError("{}: {}".format(nothing, NO_TRIANGLES))
    state = session.state()
    key = build_params.tree_key(context.scene.kdcast)
    if stale_reason(state, context.scene.name, key, arrays) is not None:
        return prepare_build(context, arrays)
    state.arrays = arrays  # materials or normals may have changed; the tree stays valid
    state.flat_arrays = None  # (flattened again, with those, when asked; its tree stays valid)
    state.export_seconds = arrays.seconds
    state.mark_current()  # whatever changed meanwhile, the tree still fits the scene
    return None


def current(context, *, smooth_normals=False, require_triangles=True,
            nothing="Nothing to trace", arrays=None):
    """Export the scene; return the session with a tree over it, rebuilt here (on this thread)
    only when stale. The arguments are pending_build's."""
    build = pending_build(context, smooth_normals=smooth_normals,
                          require_triangles=require_triangles, nothing=nothing, arrays=arrays)
    return session.state() if build is None else run_here(context, build)


def current_without(context, arrays, name):
    """The session, with a tree right for every triangle but the plain object ``name``'s."""
    state = session.state()
    key = build_params.tree_key(context.scene.kdcast)
    if not fits_all_but(state, context.scene.name, key, arrays, name):
        rebuild(context, arrays)
    return state
