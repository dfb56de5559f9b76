"""Scene settings: ``bpy.types.Scene.kdcast`` (saved with the .blend file).

The build and preview settings take their defaults and their ranges from kdcast.DEFAULTS (through
build_params), so the panel offers exactly the values the native build and renderer accept, and
kdcast's automatic values (None) are the AUTO mode of Threads and Max Depth.
"""

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty,
                       StringProperty)

from . import build_params, collisions, cost_view, native
from .build_params import AUTO, FIXED, choice_items, default_of, fixed_start, number_options
from .render_job import SHADING

# The defaults and ranges come from the native module; without it (not built, another Python)
# the settings register bare and the panel shows only why kdcast cannot load.
_kdcast = native.load()


def _live_collision_changed(settings, context):
    collisions.set_live(settings.collision_live)


_applying_preset = False  # set while a preset writes its settings, so they do not switch to Custom


def _preset_changed(settings, context):
    global _applying_preset
    kdcast = native.load()
    if settings.preset == "CUSTOM" or kdcast is None:
        return
    _applying_preset = True
    try:
        for name, value in build_params.preset_settings(kdcast, settings.preset.lower()).items():
            setattr(settings, name, value)
    finally:
        _applying_preset = False


def _preset_setting_changed(settings, context):
    """Editing a setting a preset owns by hand makes the settings Custom."""
    if not _applying_preset and settings.preset != "CUSTOM":
        settings.preset = "CUSTOM"


def _max_depth_changed(settings, context):
    """A depth typed in (or set by a script) is a fixed depth."""
    if settings.max_depth_mode != FIXED:
        settings.max_depth_mode = FIXED
    _preset_setting_changed(settings, context)


def _threads_changed(settings, context):
    """A thread count typed in (or set by a script) is a fixed count."""
    if settings.threads_mode != FIXED:
        settings.threads_mode = FIXED


# Box depths are tree levels; a region is at most a whole image (0: the whole frame).
_DEPTHS = {k: v for k, v in number_options(_kdcast, "max_depth").items() if k != "default"}
_REGION_SIZE = dict(number_options(_kdcast, "width"), default=0, min=0)


def _mode_items(automatic, description):
    return ((AUTO, automatic, description), (FIXED, "Fixed", "The number below"))


_INTERSECTOR_TEXTS = {
    "watertight": ("Watertight", "Woop, Benthin & Wald 2013 in float32: no leaks through shared "
                                 "edges"),
    "fast": ("Fast", "Moller-Trumbore in float32: faster, may leak through shared edges"),
    "float64": ("Float64", "The watertight test in double precision"),
}
_SHADOW_OFFSET_TEXTS = {
    "scaled": ("Scaled", "Off the surface by the hit's magnitude, then 1e-3 along the light: no "
                         "acne far from the origin"),
    "fixed": ("Fixed", "The course's hit point + 1e-3 along the light"),
}
_SHADING_TEXTS = {
    "simple": ("Simple", "(0.5 + |N.L|) Kd, both faces lit"),
    "shadows": ("Shadows", "Simple lighting with a shadow ray toward the light"),
    "brdf": ("BRDF", "Diffuse plus microfacet specular (Kd, Ks, shininess)"),
    "cost": ("Cost", "Each pixel coloured by the work its camera ray did in the kd-tree (nodes, "
                     "triangle tests or SAH cost; see Cost View)"),
}
_COUNTER_TEXTS = {name: texts[:2] for name, texts in cost_view.COUNTER_TEXTS.items()}


def _cost_range_top_changed(settings, context):
    """A top typed in (or set by a script) is a fixed range."""
    if settings.cost_range_mode != FIXED:
        settings.cost_range_mode = FIXED


class KDCAST_PG_settings(bpy.types.PropertyGroup):
    # Speed versus accuracy: a preset writes the build and preview settings below.
    preset: EnumProperty(
        name="Preset", description="Speed versus accuracy of the build and the preview "
                                   "(chosen from kdcast's measured trade; see docs/tradeoff.md)",
        items=(("DRAFT", "Draft", "Fastest: no perfect splits, K_T 40, Moller-Trumbore, "
                                  "half resolution upscaled"),
               ("BALANCED", "Balanced", "The defaults: perfect splits, watertight float32 test, "
                                        "full resolution"),
               ("EXACT", "Exact", "Watertight test in double precision: agrees with the float64 "
                                  "reference on every tested ray"),
               ("CUSTOM", "Custom", "The settings as edited by hand")),
        default="BALANCED", update=_preset_changed)

    # Tree build (kdcast.KdTree parameters; defaults are Wald & Havran's).
    traversal_cost: FloatProperty(
        name="Traversal Cost", description="K_T: SAH cost of stepping through one node",
        soft_min=1.0, soft_max=100.0, update=_preset_setting_changed,
        **number_options(_kdcast, "traversal_cost"))
    intersection_cost: FloatProperty(
        name="Intersection Cost", description="K_I: SAH cost of one ray-triangle test",
        soft_min=1.0, soft_max=100.0, update=_preset_setting_changed,
        **number_options(_kdcast, "intersection_cost"))
    empty_bonus: FloatProperty(
        name="Empty Bonus", description="Lambda: cost factor when a split leaves one side empty",
        update=_preset_setting_changed, **number_options(_kdcast, "empty_bonus"))
    max_depth_mode: EnumProperty(
        name="Max Depth", description="How deep the tree may grow",
        items=_mode_items("Automatic", "round(8 + 1.3 log2 N) for N triangles"),
        default=AUTO, update=_preset_setting_changed)
    max_depth: IntProperty(
        name="Depth", description="Deepest tree level (Max Depth: Fixed; 0 makes the root a "
                                  "leaf). Setting it switches Max Depth to Fixed",
        update=_max_depth_changed,
        **number_options(_kdcast, "max_depth", default=fixed_start(_kdcast, "max_depth")))
    clip: BoolProperty(
        name="Perfect Splits", description="Clip triangles to each node's box before splitting",
        default=default_of(_kdcast, "clip", True), update=_preset_setting_changed)
    leaf_size: IntProperty(
        name="Leaf Size", description="Nodes with at most this many triangles become leaves "
                                      "without a sweep; 0 = the SAH decides every leaf",
        soft_max=1024, update=_preset_setting_changed, **number_options(_kdcast, "leaf_size"))
    threads_mode: EnumProperty(
        name="Threads", description="Worker threads for build, render and queries",
        items=_mode_items("All Cores", "Every core of this machine"), default=AUTO)
    threads: IntProperty(
        name="Count", description="Worker threads (Threads: Fixed). Setting it switches Threads "
                                  "to Fixed",
        soft_max=256, update=_threads_changed,
        **number_options(_kdcast, "threads", default=fixed_start(_kdcast, "threads")))

    # Preview render.
    shading: EnumProperty(
        name="Shading", description="Lighting model of the ray-cast preview",
        items=tuple((name.upper(), *_SHADING_TEXTS[name]) for name in SHADING),
        default="SIMPLE")
    smooth_normals: BoolProperty(
        name="Smooth Normals", description="Interpolate vertex normals across each triangle",
        default=default_of(_kdcast, "smooth_normals", False))
    resolution_x: IntProperty(name="Width", description="Preview width in pixels",
                              soft_max=16384, subtype="PIXEL",
                              **number_options(_kdcast, "width", default=640))
    resolution_y: IntProperty(name="Height", description="Preview height in pixels",
                              soft_max=16384, subtype="PIXEL",
                              **number_options(_kdcast, "height", default=480))
    region_size: IntProperty(
        name="Region", description="Render only the centred square of this size; 0 = full frame "
                                   "(the course rendered the centre 201 x 201 pixels)",
        soft_max=16384, subtype="PIXEL", **_REGION_SIZE)
    resolution_scale: FloatProperty(
        name="Resolution Scale", description="Render at this fraction of the width and height, "
                                             "then upscale (nearest pixel) to the full size",
        soft_min=0.05, subtype="FACTOR", update=_preset_setting_changed,
        **number_options(_kdcast, "resolution_scale"))
    intersector: EnumProperty(
        name="Intersector", description="The ray-triangle test of every preview ray",
        items=choice_items(_kdcast, "intersector", _INTERSECTOR_TEXTS),
        default=default_of(_kdcast, "intersector", "watertight").upper(),
        update=_preset_setting_changed)
    shadow_offset: EnumProperty(
        name="Shadow Offset", description="Where shadow rays start",
        items=choice_items(_kdcast, "shadow_offset", _SHADOW_OFFSET_TEXTS),
        default=default_of(_kdcast, "shadow_offset", "scaled").upper(),
        update=_preset_setting_changed)
    cost_counter: EnumProperty(
        name="Counter", description="What the Cost shading shows per pixel",
        items=choice_items(_kdcast, "cost", _COUNTER_TEXTS),
        default=default_of(_kdcast, "cost", "nodes").upper())
    cost_range_mode: EnumProperty(
        name="Range", description="The Cost shading's colour scale",
        items=((AUTO, "Automatic", "0 to the 99th percentile of the pixels: a few extreme rays "
                                   "do not wash out the rest"),
               (FIXED, "Fixed", "0 to the number below (the same scale for every render)")),
        default=AUTO)
    cost_range_top: FloatProperty(
        name="Top", description="The count the brightest colour stands for (Range: Fixed; "
                                "higher counts take it too). Setting it switches Range to Fixed",
        default=100.0, min=1e-3, soft_max=10000.0, update=_cost_range_top_changed)
    accelerator: EnumProperty(
        name="Accelerator", description="What the preview's rays are traced through",
        items=(("KDTREE", "Kd-tree", "The SAH kd-tree"),
               ("BRUTE", "None (linear list)", "Every triangle tested by every ray")),
        default="KDTREE")
    view: EnumProperty(
        name="View", description="Where the preview looks from",
        items=(("AUTO", "Auto", "The 3D view the button was pressed in, else the active camera"),
               ("CAMERA", "Active Camera", "The scene's active camera"),
               ("VIEWPORT", "3D View", "The current 3D Viewport's view")),
        default="AUTO")

    # Bounding boxes.
    box_min_depth: IntProperty(name="Min Depth", description="Shallowest tree level drawn",
                               **_DEPTHS, default=0)
    box_max_depth: IntProperty(name="Max Depth", description="Deepest tree level drawn",
                               **_DEPTHS, default=_DEPTHS.get("max", 0))
    boxes_leaves_only: BoolProperty(name="Leaves Only", description="Draw only leaf boxes",
                                    default=False)

    # Collision detection.
    collision_live: BoolProperty(
        name="Live", description="Re-run collision detection whenever the active object changes",
        default=False, update=_live_collision_changed)

    # Report.
    report_json_path: StringProperty(name="JSON", subtype="FILE_PATH",
                                     description="Also write the report here as JSON (optional)")
    report_markdown_path: StringProperty(
        name="Markdown", subtype="FILE_PATH",
        description="Also write the report here as Markdown (optional)")


CLASSES = (KDCAST_PG_settings,)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.kdcast = PointerProperty(type=KDCAST_PG_settings)


def unregister():
    del bpy.types.Scene.kdcast
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
