"""Scene settings: ``bpy.types.Scene.kdcast`` (saved with the .blend file).

The build and preview settings take their defaults and their ranges from kdcast.DEFAULTS (through
build_params), so the panel offers exactly the values the native build and renderer accept, and
kdcast's automatic values (None) are the AUTO mode of Threads and Max Depth.
"""

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty,
                       StringProperty)

from . import build_params, collisions, cost_view, native, tone_curve
from .build_params import AUTO, FIXED, choice_items, default_of, fixed_start, number_options
from .render_job import CUSTOM_SIZE, SCENE_SIZE, SHADING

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


def _resolution_changed(settings, context):
    """A width or height typed in (or set by a script) is a custom size."""
    if settings.resolution_mode != CUSTOM_SIZE:
        settings.resolution_mode = CUSTOM_SIZE


# Box depths are tree levels; a region is at most a whole image (0: the whole frame).
_DEPTHS = {k: v for k, v in number_options(_kdcast, "max_depth").items() if k != "default"}
_REGION_SIZE = dict(number_options(_kdcast, "width"), default=0, min=0)
# Nobody keyframes these settings: no animation dot beside them in the panel.
_STILL = dict(options=set())


def _doc(name):
    return build_params.description_of(_kdcast, name)


def _mode_items(automatic, description):
    return ((AUTO, automatic, description), (FIXED, "Fixed", "The number below"))


_INTERSECTOR_TEXTS = {
    "watertight": ("Watertight", "No ray slips through an edge two triangles share"),
    "fast": ("Fast", "A single-ray test that can let a ray through exactly at a shared edge"),
    "float64": ("Float64", "Watertight in double precision: the slowest and most exact"),
}
_SHADOW_OFFSET_TEXTS = {
    "scaled": ("Scaled Offset", "Start shadow rays further off surfaces far from the origin: no "
                         "speckled shadows in large scenes"),
    "fixed": ("Fixed Offset", "Start shadow rays a small constant step toward the light (can speckle "
                       "surfaces far from the origin)"),
}
_SHADING_TEXTS = {
    "simple": ("Simple", "Diffuse light, both sides of every face lit: the quickest"),
    "shadows": ("Shadows", "Simple lighting plus shadows cast toward the light"),
    "brdf": ("BRDF", "Diffuse plus glossy highlights from the material's specular settings"),
    "cost": ("Cost", "Each pixel coloured by the work its camera ray did in the kd-tree (nodes, "
                     "leaves, triangle tests or their sum; the Cost View panel reads it)"),
}
_COUNTER_TEXTS = {name: texts[:2] for name, texts in cost_view.COUNTER_TEXTS.items()}


def _cost_range_top_changed(settings, context):
    """A top typed in (or set by a script) is a fixed range."""
    if settings.cost_range_mode != FIXED:
        settings.cost_range_mode = FIXED


class KDCAST_PG_settings(bpy.types.PropertyGroup):
    # Speed versus accuracy: a preset writes the build and preview settings below.
    preset: EnumProperty(
        name="Preset", description="Speed versus accuracy of the build and the preview; editing "
                                   "a setting a preset chooses makes it Custom",
        items=(("DRAFT", "Draft", "Quickest: a coarser tree built in less time, and the "
                                  "preview at half the width and height, enlarged"),
               ("BALANCED", "Balanced", "The defaults: perfect splits, the watertight test, "
                                        "full resolution"),
               ("EXACT", "Exact", "Ray tests in double precision: the slowest, the most "
                                  "exact"),
               ("CUSTOM", "Custom", "The settings as edited by hand")),
        default="BALANCED", update=_preset_changed, **_STILL)

    # Tree build (kdcast.KdTree parameters).
    traversal_cost: FloatProperty(
        name="Node Cost", description=_doc("traversal_cost"), soft_min=1.0, soft_max=100.0,
        update=_preset_setting_changed, **_STILL,
        **number_options(_kdcast, "traversal_cost", precision=3))
    intersection_cost: FloatProperty(
        name="Triangle Cost", description=_doc("intersection_cost"), soft_min=1.0,
        soft_max=100.0, update=_preset_setting_changed, **_STILL,
        **number_options(_kdcast, "intersection_cost", precision=3))
    empty_bonus: FloatProperty(
        name="Empty Bonus", description=_doc("empty_bonus"), subtype="FACTOR",
        update=_preset_setting_changed, **_STILL,
        **number_options(_kdcast, "empty_bonus", precision=3))
    max_depth_mode: EnumProperty(
        name="Max Depth", description="How deep the tree may grow",
        items=_mode_items("Automatic", "Deeper for scenes with more triangles"),
        default=AUTO, update=_preset_setting_changed, **_STILL)
    max_depth: IntProperty(
        name="Depth", description=_doc("max_depth").rstrip(".") + ". Setting it switches Max "
                                                                  "Depth to Fixed",
        update=_max_depth_changed, **_STILL,
        **number_options(_kdcast, "max_depth", default=fixed_start(_kdcast, "max_depth")))
    clip: BoolProperty(
        name="Perfect Splits", description=_doc("clip"),
        default=default_of(_kdcast, "clip", True), update=_preset_setting_changed, **_STILL)
    leaf_size: IntProperty(
        name="Leaf Size", description=_doc("leaf_size"), soft_max=1024,
        update=_preset_setting_changed, **_STILL, **number_options(_kdcast, "leaf_size"))
    instancing: EnumProperty(
        name="Instancing", description="How repeated geometry (linked duplicates, collection "
                                       "and geometry-nodes instances, particles) is modelled",
        items=(("AUTO", "Auto", "Each unique mesh is stored once and every instance costs a "
                                "transform (a two-level tree), whenever some geometry repeats"),
               ("OFF", "Off", "Every instance's triangles are copied into one world-space tree")),
        default="AUTO", **_STILL)
    threads_mode: EnumProperty(
        name="Threads", description="Worker threads for the build, the preview and the queries",
        items=_mode_items("All Cores", "Every core of this machine"), default=AUTO, **_STILL)
    threads: IntProperty(
        name="Count", description=_doc("threads") + ". Setting it switches Threads to Fixed",
        soft_max=256, update=_threads_changed, **_STILL,
        **number_options(_kdcast, "threads", default=fixed_start(_kdcast, "threads")))

    # Preview render.
    shading: EnumProperty(
        name="Shading", description="Lighting of the preview",
        items=tuple((name.upper(), *_SHADING_TEXTS[name]) for name in SHADING),
        default="SIMPLE", **_STILL)
    smooth_normals: BoolProperty(
        name="Smooth Normals", description=_doc("smooth_normals"),
        default=default_of(_kdcast, "smooth_normals", False), **_STILL)
    resolution_mode: EnumProperty(
        name="Size", description="The preview's size in pixels",
        items=((SCENE_SIZE, "Scene Output", "The scene's output size (Output Properties > "
                                            "Resolution X, Y and %): the camera frame's framing"),
               (CUSTOM_SIZE, "Custom", "The width and height below")),
        default=SCENE_SIZE, **_STILL)
    resolution_x: IntProperty(
        name="Width", description=_doc("width") + ". Setting it switches Size to Custom",
        soft_max=16384, subtype="PIXEL", update=_resolution_changed, **_STILL,
        **number_options(_kdcast, "width", default=640))
    resolution_y: IntProperty(
        name="Height", description=_doc("height") + ". Setting it switches Size to Custom",
        soft_max=16384, subtype="PIXEL", update=_resolution_changed, **_STILL,
        **number_options(_kdcast, "height", default=480))
    region_size: IntProperty(
        name="Region", description="Render only a centred square of this many pixels, for a "
                                   "quick look at the middle of the frame; 0 renders it all",
        soft_max=16384, subtype="PIXEL", **_STILL, **_REGION_SIZE)
    resolution_scale: FloatProperty(
        name="Scale", description=_doc("resolution_scale"), soft_min=0.05, subtype="FACTOR",
        update=_preset_setting_changed, **_STILL,
        **number_options(_kdcast, "resolution_scale", precision=2))
    intersector: EnumProperty(
        name="Ray Test", description=_doc("intersector").split(":")[0].capitalize() + " of "
                                     "every preview ray",
        items=choice_items(_kdcast, "intersector", _INTERSECTOR_TEXTS),
        default=default_of(_kdcast, "intersector", "watertight").upper(),
        update=_preset_setting_changed, **_STILL)
    shadow_offset: EnumProperty(
        name="Shadows", description="Where shadow rays start",
        items=choice_items(_kdcast, "shadow_offset", _SHADOW_OFFSET_TEXTS),
        default=default_of(_kdcast, "shadow_offset", "scaled").upper(),
        update=_preset_setting_changed, **_STILL)
    cost_counter: EnumProperty(
        name="Counter", description="What the Cost shading shows per pixel",
        items=choice_items(_kdcast, "cost", _COUNTER_TEXTS),
        default=default_of(_kdcast, "cost", "nodes").upper(), **_STILL)
    cost_range_mode: EnumProperty(
        name="Range", description="The Cost shading's colour scale",
        items=((AUTO, "Automatic", "0 to the 99th percentile of the pixels: a few extreme rays "
                                   "do not wash out the rest"),
               (FIXED, "Fixed", "0 to the number below (the same scale for every render)")),
        default=AUTO, **_STILL)
    cost_range_top: FloatProperty(
        name="Top", description="The count the brightest colour stands for (Range: Fixed; "
                                "higher counts take it too). Setting it switches Range to Fixed",
        default=100.0, min=1e-3, soft_max=10000.0, update=_cost_range_top_changed, **_STILL)
    accelerator: EnumProperty(
        name="Trace With", description="What the preview's rays are traced through: the kd-tree, "
                                       "or every triangle for every ray to compare against",
        items=(("KDTREE", "Kd-tree", "The kd-tree: fast"),
               ("BRUTE", "Every Triangle", "No tree: every triangle tested by every ray, very "
                                           "slow on large scenes (the reference to compare "
                                           "the kd-tree's speed with)")),
        default="KDTREE", **_STILL)
    view: EnumProperty(
        name="View", description="Where the preview looks from",
        items=(("AUTO", "Auto", "The 3D view the button was pressed in, else the active camera"),
               ("CAMERA", "Active Camera", "The scene's active camera"),
               ("VIEWPORT", "3D View", "The current 3D Viewport's view")),
        default="AUTO", **_STILL)
    tone: EnumProperty(
        name="Highlights", description="How colours brighter than white are shown",
        items=((tone_curve.SOFT, "Soft", "Bright colours roll off gently toward white, so "
                                         "lit surfaces keep their shading"),
               (tone_curve.CLIP, "Clip", "Colours as rendered, anything brighter than white cut "
                                         "to white (what kdcast_run.py's preview.png shows)")),
        default=tone_curve.SOFT, **_STILL)
    confirm_seconds: FloatProperty(
        name="Ask Over", description="Before a preview predicted to take longer than this, say "
                                     "how long and ask first (0: never ask)",
        default=10.0, min=0.0, soft_max=600.0, unit="TIME_ABSOLUTE", **_STILL)

    # Bounding boxes.
    box_level: EnumProperty(
        name="Level", description="Which tree's boxes an instanced scene (a two-level tree) "
                                  "draws",
        items=(("TOP", "Instances", "The top level: the kd-tree over the instances' boxes"),
               ("OBJECT", "Active Object", "The mesh tree of the active object (or of the "
                                           "first instance it makes), where it stands")),
        default="TOP", **_STILL)
    box_min_depth: IntProperty(name="Depth From", description="Shallowest tree level drawn",
                               **_DEPTHS, default=0, **_STILL)
    box_max_depth: IntProperty(name="To", description="Deepest tree level drawn",
                               **_DEPTHS, default=_DEPTHS.get("max", 0), **_STILL)
    boxes_leaves_only: BoolProperty(name="Leaves Only", description="Draw only the boxes of "
                                                                    "leaves (nodes that hold "
                                                                    "triangles)",
                                    default=False, **_STILL)

    # Collision detection.
    collision_live: BoolProperty(
        name="Live", description="Detect collisions again whenever the active object moves or "
                                 "changes",
        default=False, update=_live_collision_changed, **_STILL)

    # Report.
    report_json_path: StringProperty(
        name="JSON", subtype="FILE_PATH", description="Also write the report here as JSON, "
                                                      "into a folder that exists (optional)",
        **_STILL)
    report_markdown_path: StringProperty(
        name="Markdown", subtype="FILE_PATH",
        description="Also write the report here as Markdown, into a folder that exists "
                    "(optional)", **_STILL)


CLASSES = (KDCAST_PG_settings,)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.kdcast = PointerProperty(type=KDCAST_PG_settings)


def unregister():
    del bpy.types.Scene.kdcast
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
