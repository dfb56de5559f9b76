"""The session's kd-tree of the scene: exported from the depsgraph, rebuilt only when stale.

``current(context)`` is what the operators call before they trace: the export is cheap (numpy
copies), and the tree is rebuilt only when the scene, the geometry or the build settings differ
from the last build (tree_build.stale_reason says which).
"""

from . import build_params, native, session
from .errors import UserError
from .export import export_scene
from .tree_build import TreeBuild, fits_all_but, stale_reason

NO_TRIANGLES = ("the scene has no visible mesh triangles (hidden, non-render and kdcast's own "
                "objects are left out): add a mesh or show one")


def export(context, *, smooth_normals=False):
    """The scene as SceneArrays, as a render of the context's view layer would see it."""
    return export_scene(context.evaluated_depsgraph_get(), smooth_normals=smooth_normals)


def prepare_build(context, arrays):
    """A TreeBuild of ``arrays`` with the scene's build settings (run it anywhere)."""
    kdcast = native.require("tree")
    return TreeBuild(kdcast, arrays, build_params.kdtree_arguments(context.scene.kdcast),
                     context.scene.name)


def rebuild(context, arrays):
    """Build the tree over ``arrays`` now, on this thread, and make it the session's."""
    build = prepare_build(context, arrays)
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
    return build.store(session.state(), tree, seconds)


def current(context, *, smooth_normals=False, require_triangles=True,
            nothing="Nothing to trace"):
    """Export the scene; return the session with a tree over it, rebuilt only when stale.
    Without triangles (and ``require_triangles``) the error starts with ``nothing``, what the
    caller could not do."""
    native.require("tree")
    arrays = export(context, smooth_normals=smooth_normals)
    if require_triangles and arrays.triangle_count == 0:
        raise UserError("{}: {}".format(nothing, NO_TRIANGLES))
    state = session.state()
    key = build_params.tree_key(context.scene.kdcast)
    if stale_reason(state, context.scene.name, key, arrays) is not None:
        return rebuild(context, arrays)
    state.arrays = arrays  # materials or normals may have changed; the tree stays valid
    state.export_seconds = arrays.seconds
    return state


def current_without(context, arrays, name):
    """The session, with a tree right for every triangle but the plain object ``name``'s."""
    state = session.state()
    key = build_params.tree_key(context.scene.kdcast)
    if not fits_all_but(state, context.scene.name, key, arrays, name):
        rebuild(context, arrays)
    return state
