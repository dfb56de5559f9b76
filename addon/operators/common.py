"""What every kdcast operator shares: error reporting and an up-to-date tree of the scene."""

import time
import traceback

from .. import native, session
from ..export import export_scene
from ..props import build_parameters


class OperatorError(Exception):
    """A problem the user can fix; its message is shown as the operator's error report."""


def reported(operator, function, *args):
    """Run ``function``; any failure becomes ``self.report({'ERROR'}, ...)`` + {'CANCELLED'}."""
    try:
        return function(*args)
    except (OperatorError, native.NativeUnavailable) as exc:
        operator.report({"ERROR"}, str(exc))
    except (ValueError, TypeError) as exc:  # kdcast's input validation, the exporter's checks
        operator.report({"ERROR"}, str(exc))
    except Exception as exc:  # a bug: keep Blender running and leave the trace in the console
        traceback.print_exc()
        operator.report({"ERROR"}, "kdcast failed: {}: {}".format(type(exc).__name__, exc))
    return {"CANCELLED"}


def settings_of(context):
    return context.scene.kdcast


def export(context, *, smooth_normals=False):
    return export_scene(context.evaluated_depsgraph_get(), smooth_normals=smooth_normals)


def tree_key(context):
    params = build_parameters(settings_of(context))
    params.pop("threads")  # the thread count does not change the tree
    return params


def scene_state(context, *, smooth_normals=False, require_triangles=True):
    """Export the scene and return the session with a tree over it, rebuilt only when needed.

    The export is cheap (numpy copies); the tree is rebuilt only when the geometry, the scene
    or the build settings differ from the last build.
    """
    kdcast = native.require("tree")
    arrays = export(context, smooth_normals=smooth_normals)
    if require_triangles and arrays.triangle_count == 0:
        raise OperatorError("Nothing to trace: the scene has no visible mesh triangles (hidden, "
                            "non-render and kdcast's own objects are left out)")
    state = session.state()
    key = tree_key(context)
    fresh = (state.tree is not None and state.scene_name == context.scene.name
             and state.build_settings == key and arrays.same_geometry(state.arrays))
    if not fresh:
        build_tree(kdcast, context, arrays)
    else:
        state.arrays = arrays  # materials or normals may have changed; the tree stays valid
    state.export_seconds = arrays.seconds
    return state


def build_tree(kdcast, context, arrays):
    state = session.state()
    params = build_parameters(settings_of(context))
    start = time.perf_counter()
    # The build runs natively with the GIL released; the callback (on this, Blender's main
    # thread) drives the cursor progress indicator so a long build is never silent.
    # (Live collision handlers pass a scene-only context without a window manager.)
    wm = getattr(context, "window_manager", None)
    if wm is None:
        tree = kdcast.KdTree(arrays.vertices, arrays.triangles, **params)
    else:
        wm.progress_begin(0.0, 1.0)
        try:
            tree = kdcast.KdTree(arrays.vertices, arrays.triangles, **params,
                                 progress=lambda fraction: wm.progress_update(fraction) or True)
        finally:
            wm.progress_end()
    wall = time.perf_counter() - start
    state.scene_name = context.scene.name
    state.arrays = arrays
    state.tree = tree
    state.brute = None
    state.stats = dict(tree.stats)
    state.stats.setdefault("build_seconds", wall)
    state.build_settings = tree_key(context)
    state.threads = params["threads"]
    state.clear_render()
    return state


def brute_force(kdcast, state):
    """The linear-list accelerator over the session's arrays (built once per tree)."""
    if state.brute is None:
        state.brute = kdcast.BruteForce(state.arrays.vertices, state.arrays.triangles)
    return state.brute


def redraw_areas(context, *types):
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if not types or area.type in types:
            area.tag_redraw()
