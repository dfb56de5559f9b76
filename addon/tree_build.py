"""One kd-tree build over exported arrays, and whether the session's tree is still current (no bpy).

A TreeBuild is prepared on the main thread, ``run`` anywhere (it touches only numpy arrays and
kdcast, so a BackgroundJob can run it on a worker thread with progress and cancel, as the preview
renders), and ``store``d into the session on the main thread.
"""

import time

from .readable import count, duration


class TreeBuild:
    def __init__(self, kdcast, arrays, arguments, scene_name):
        self.kdcast = kdcast
        self.arrays = arrays          # scene_arrays.SceneArrays
        self.arguments = arguments    # build_params.kdtree_arguments(settings)
        self.scene_name = scene_name
        self.scene_objects = None     # names of the objects rendered (export.rendered_objects)

    def run(self, progress=None):
        """(kdcast.KdTree, wall seconds); ``progress(fraction)`` returning False cancels it."""
        start = time.perf_counter()
        extra = {} if progress is None else dict(progress=progress)
        tree = self.kdcast.KdTree(self.arrays.vertices, self.arrays.triangles, **self.arguments,
                                  **extra)
        return tree, time.perf_counter() - start

    def store(self, state, tree, seconds):
        """Make ``tree`` the session's tree; earlier renders no longer describe it."""
        state.scene_name = self.scene_name
        state.arrays = self.arrays
        state.tree = tree
        state.brute = None
        state.stats = dict(tree.stats)
        state.stats.setdefault("build_seconds", seconds)
        state.build_settings = {k: v for k, v in self.arguments.items() if k != "threads"}
        state.threads = self.arguments.get("threads")
        state.export_seconds = self.arrays.seconds
        state.clear_render()
        return state


def stats_summary(stats):
    """One line about a built tree (kdcast.KdTree.stats), for the Info report: the panel writes
    the same numbers the same way (readable)."""
    return "{} triangles, {} nodes, {} leaves, depth {}-{}, built in {}".format(
        count(stats["triangles"]), count(stats["nodes"]), count(stats["leaves"]),
        stats["min_depth"], stats["max_depth"], duration(stats["build_seconds"]))


def stale_reason(state, scene_name, key, arrays):
    """Why the session's tree does not fit this scene, these settings (build_params.tree_key) and
    these exported arrays; None when it still does."""
    if state.tree is None:
        return "no tree built yet"
    if state.scene_name != scene_name:
        return "built for scene '{}'".format(state.scene_name)
    if state.build_settings != key:
        return "the build settings changed"
    if not arrays.same_geometry(state.arrays):
        return "the geometry changed"
    return None


def fits_all_but(state, scene_name, key, arrays, name):
    """True when the session's tree is right for every triangle except the plain object ``name``'s
    (collision detection leaves that object's own triangles out, so it may have moved)."""
    return (state.tree is not None and state.scene_name == scene_name
            and state.build_settings == key and arrays.same_geometry_except(state.arrays, name))


def brute_force(kdcast, state):
    """The linear list over the session's arrays (built once per tree)."""
    if state.brute is None:
        state.brute = kdcast.BruteForce(state.arrays.vertices, state.arrays.triangles)
    return state.brute
