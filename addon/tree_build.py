"""One kd-tree build over exported arrays, and whether the session's tree is still current (no bpy).

A TreeBuild is prepared on the main thread, ``run`` anywhere (it touches only numpy arrays and
kdcast, so a BackgroundJob can run it on a worker thread with progress and cancel, as the preview
renders), and ``store``d into the session on the main thread.
"""

import contextlib
import re
import time

from .instanced_arrays import InstancedArrays
from .readable import count, duration

# InstanceTree takes the cost settings of KdTree's that shape its top level; max_depth there is
# the mesh trees' (the top level's automatic depth follows the instance count).
TOP_LEVEL_ARGUMENTS = ("traversal_cost", "intersection_cost", "empty_bonus", "threads")


class TreeBuild:
    def __init__(self, kdcast, arrays, arguments, scene_name):
        self.kdcast = kdcast
        self.arrays = arrays          # scene_arrays.SceneArrays
        self.arguments = arguments    # build_params.kdtree_arguments(settings)
        self.scene_name = scene_name
        self.scene_objects = None     # names of the objects rendered (export.rendered_objects)
        self.moved_tree = None        # an InstanceTree whose instances only moved: update() it

    @property
    def instanced(self):
        return isinstance(self.arrays, InstancedArrays)

    def run(self, progress=None):
        """(kdcast.KdTree or kdcast.InstanceTree, wall seconds); ``progress(fraction)``
        returning False cancels it."""
        start = time.perf_counter()
        if self.moved_tree is not None:
            tree = self.moved_tree
            with self._naming_objects():
                tree.update(self.arrays.native_matrices(), **_progress(progress))
        elif self.instanced:
            with self._naming_objects():
                tree = self._instance_tree(progress)
        else:
            tree = self.kdcast.KdTree(self.arrays.vertices, self.arrays.triangles,
                                      **self.arguments, **_progress(progress))
        return tree, time.perf_counter() - start

    @contextlib.contextmanager
    def _naming_objects(self):
        """kdcast.InstanceTree's refusal of a transform names instance_matrix[n]: say which
        object that is."""
        try:
            yield
        except ValueError as exc:
            found = re.search(r"instance_matrix\[(\d+)\]", str(exc))
            if found is None:
                raise
            source = int(self.arrays.native.instance_source[int(found.group(1))])
            exported = self.arrays.objects[source]
            where = "'{}'".format(exported.name) + (
                " (an instance made by '{}')".format(exported.instancer)
                if exported.instancer else "")
            raise ValueError("Object {} cannot be traced: {}".format(where, exc)) from exc

    def _instance_tree(self, progress):
        """Every mesh part's KdTree in object space, then the top level over the instances; the
        progress is shared by triangle count (the top level's is the last 5 %)."""
        parts = self.arrays.part_arrays()
        total = max(1, sum(len(triangles) for _, triangles, _ in parts))
        meshes, done = [], 0
        for vertices, triangles, _ in parts:
            share = 0.95 * len(triangles) / total
            base = 0.95 * done / total
            extra = {} if progress is None else dict(
                progress=lambda f, base=base, share=share: progress(base + share * f))
            meshes.append(self.kdcast.KdTree(vertices, triangles, **self.arguments, **extra))
            done += len(triangles)
        top = {k: self.arguments[k] for k in TOP_LEVEL_ARGUMENTS if k in self.arguments}
        extra = {} if progress is None else dict(progress=lambda f: progress(0.95 + 0.05 * f))
        return self.kdcast.InstanceTree(meshes, self.arrays.native.instance_part,
                                        self.arrays.native_matrices(), **top, **extra)

    def store(self, state, tree, seconds):
        """Make ``tree`` the session's tree; earlier renders no longer describe it."""
        state.scene_name = self.scene_name
        state.arrays = self.arrays
        state.tree = tree
        state.brute = state.flat_arrays = state.flat_tree = None
        state.counted = getattr(self.arrays, "counted", None)
        state.stats = dict(tree.stats)
        if self.instanced:
            state.stats.update(self.arrays.counts(), tree_instances=tree.stats["instances"])
            state.stats["triangles"] = self.arrays.triangle_count
            # The tree's own build time is its top level's; this build made the mesh trees too.
            state.stats["top_level_seconds"] = state.stats.get("build_seconds")
            state.stats["build_seconds"] = seconds
        else:
            state.stats.setdefault("build_seconds", seconds)
        state.stats["update"] = None
        if self.moved_tree is not None:
            # InstanceTree.update refits the top level's planes, or rebuilds it when that costs
            # too much: stats["top_level"] says which.
            how = {"refit": "refitted", "rebuilt": "rebuilt"}.get(tree.stats.get("top_level"))
            state.stats["update"] = "top level only{}, in {}".format(
                " ({})".format(how) if how else "", duration(seconds))
        state.build_settings = {k: v for k, v in self.arguments.items() if k != "threads"}
        state.threads = self.arguments.get("threads")
        state.export_seconds = self.arrays.seconds
        state.clear_render()
        return state


def stats_summary(stats):
    """One line about a built tree (kdcast.KdTree.stats), for the Info report: the panel writes
    the same numbers the same way (readable)."""
    line = "{} triangles, {} nodes, {} leaves, depth {}-{}, built in {}".format(
        count(stats["triangles"]), count(stats["nodes"]), count(stats["leaves"]),
        stats["min_depth"], stats["max_depth"], duration(stats["build_seconds"]))
    if stats.get("instances") is None:
        return line
    return "{} instances of {} meshes ({} triangles stored), top level: {}{}".format(
        count(stats["instances"]), count(stats["meshes"]), count(stats["unique_triangles"]), line,
        "; objects moved: " + stats["update"] if stats.get("update") else "")


def _progress(progress):
    return {} if progress is None else dict(progress=progress)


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


def only_moved(state, scene_name, key, arrays):
    """True when the session's InstanceTree fits ``arrays`` but for the instances' transforms
    (then InstanceTree.update rebuilds its top level only)."""
    return (isinstance(arrays, InstancedArrays) and state.tree is not None
            and hasattr(state.tree, "update") and state.scene_name == scene_name
            and state.build_settings == key and arrays.only_moved(state.arrays))


def fits_all_but(state, scene_name, key, arrays, name):
    """True when the session's tree is right for every triangle except the plain object ``name``'s
    (collision detection leaves that object's own triangles out, so it may have moved)."""
    return (state.tree is not None and state.scene_name == scene_name
            and state.build_settings == key and arrays.same_geometry_except(state.arrays, name))


def flattened(state):
    """The session's scene as world-space SceneArrays (an instanced scene flattened once per
    tree): what the linear list and the cost view trace."""
    if not isinstance(state.arrays, InstancedArrays):
        return state.arrays
    if state.flat_arrays is None:
        state.flat_arrays = state.arrays.flatten()
    return state.flat_arrays


def flat_tree(kdcast, state):
    """A single-level KdTree over the flattened scene, with the session's build settings: the
    session's own tree unless that is an InstanceTree (then built once per tree)."""
    if not isinstance(state.arrays, InstancedArrays):
        return state.tree
    if state.flat_tree is None:
        arrays = flattened(state)
        state.flat_tree = kdcast.KdTree(arrays.vertices, arrays.triangles, **state.build_settings,
                                        threads=state.threads)
    return state.flat_tree


def brute_force(kdcast, state):
    """The linear list over the session's (flattened) arrays (built once per tree)."""
    if state.brute is None:
        arrays = flattened(state)
        state.brute = kdcast.BruteForce(arrays.vertices, arrays.triangles)
    return state.brute
