"""The add-on's last results, kept in Python (never in bpy data, so undo cannot invalidate them).

``state()`` is what the panels, the report and headless scripts read. Loading another .blend
file starts a fresh session.
"""

from dataclasses import dataclass, field

import bpy


@dataclass
class SessionState:
    scene_name: "str | None" = None
    arrays: object = None          # scene_arrays.SceneArrays the tree was built from
    tree: object = None            # kdcast.KdTree
    brute: object = None           # kdcast.BruteForce over the same arrays, built on demand
    # An instanced scene (tree is a kdcast.InstanceTree, arrays InstancedArrays) flattened, and a
    # single-level tree over it, on demand: the linear list and the cost view trace those.
    flat_arrays: object = None
    flat_tree: object = None
    render_route: "str | None" = None  # what the last preview traced (report, panel)
    counted: object = None  # the memory guard's counts of the scene the tree was built over
    stats: dict = field(default_factory=dict)
    export_seconds: "float | None" = None
    build_settings: dict = field(default_factory=dict)
    # Preview: the last render per accelerator.
    fps_kdtree: "float | None" = None
    fps_brute: "float | None" = None
    render_seconds_kdtree: "float | None" = None
    render_seconds_brute: "float | None" = None
    pixels: "int | None" = None
    width: "int | None" = None
    height: "int | None" = None
    shading: "str | None" = None
    smooth_normals: "bool | None" = None
    threads: "int | None" = None
    view_source: "str | None" = None
    # The last Cost render: its summary (cost_view.summary) and kdcast.RenderCounts.
    cost: "dict | None" = None
    cost_counts: object = None
    # Interactive results.
    last_pick: "dict | None" = None
    last_collision: "dict | None" = None
    render_progress: "float | None" = None   # 0..1 while a modal preview runs
    build_progress: "float | None" = None    # 0..1 while a modal Build Tree runs
    # Staleness (scene_changes.py): why the results above no longer describe the scene, and
    # what the tree was built over, to tell later changes from the build's own scene.
    out_of_date: "str | None" = None
    scene_objects: "frozenset | None" = None  # export.rendered_objects() at the build
    own_updates: set = field(default_factory=set)  # objects whose selection kdcast just changed
    changed_while_building: "str | None" = None

    def busy(self):
        """What runs in the background now ('build', 'preview'), or None."""
        if self.build_progress is not None:
            return "build"
        if self.render_progress is not None:
            return "preview"
        return None

    def mark_current(self):
        """The results describe the scene again (a build, or a check found the tree valid)."""
        self.out_of_date = None
    predicted_seconds: "float | None" = None  # a slow preview's prediction, asked about first

    def clear_render(self):
        self.fps_kdtree = self.fps_brute = None
        self.render_seconds_kdtree = self.render_seconds_brute = None
        self.pixels = None
        self.cost = self.cost_counts = None


_state = SessionState()


def state():
    return _state


def reset():
    global _state
    _state = SessionState()
    return _state


@bpy.app.handlers.persistent
def _on_load_post(*_args):
    reset()


def register():
    if _on_load_post not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(_on_load_post)


def unregister():
    if _on_load_post in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_on_load_post)
    reset()
