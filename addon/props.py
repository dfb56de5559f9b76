"""Scene settings: ``bpy.types.Scene.kdcast`` (saved with the .blend file)."""

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty,
                       StringProperty)


def _live_collision_changed(settings, context):
    from .operators import collide  # late: operators import this module
    collide.set_live(settings.collision_live)


class KDCAST_PG_settings(bpy.types.PropertyGroup):
    # Tree build (kdcast.KdTree parameters; defaults are Wald & Havran's).
    traversal_cost: FloatProperty(
        name="Traversal Cost", description="K_T: SAH cost of stepping through one node",
        default=15.0, min=0.0, soft_max=100.0)
    intersection_cost: FloatProperty(
        name="Intersection Cost", description="K_I: SAH cost of one ray-triangle test",
        default=20.0, min=1e-3, soft_max=100.0)
    empty_bonus: FloatProperty(
        name="Empty Bonus", description="Lambda: cost factor when a split leaves one side empty",
        default=0.8, min=0.0, max=1.0)
    max_depth: IntProperty(
        name="Max Depth", description="Deepest tree level; 0 = round(8 + 1.3 log2 N)",
        default=0, min=0, max=64)
    clip: BoolProperty(
        name="Perfect Splits", description="Clip triangles to each node's box before splitting",
        default=True)
    threads: IntProperty(
        name="Threads", description="Worker threads for build, render and queries; 0 = all cores",
        default=0, min=0, max=1024)

    # Preview render.
    shading: EnumProperty(
        name="Shading", description="Lighting model of the ray-cast preview",
        items=(("SIMPLE", "Simple", "(0.5 + |N.L|) Kd, both faces lit"),
               ("SHADOWS", "Shadows", "Simple lighting with a shadow ray toward the light"),
               ("BRDF", "BRDF", "Diffuse plus microfacet specular (Kd, Ks, shininess)")),
        default="SIMPLE")
    smooth_normals: BoolProperty(
        name="Smooth Normals", description="Interpolate vertex normals across each triangle",
        default=False)
    resolution_x: IntProperty(name="Width", description="Preview width in pixels",
                              default=640, min=1, max=16384, subtype="PIXEL")
    resolution_y: IntProperty(name="Height", description="Preview height in pixels",
                              default=480, min=1, max=16384, subtype="PIXEL")
    region_size: IntProperty(
        name="Region", description="Render only the centred square of this size; 0 = full frame "
                                   "(the course rendered the centre 201 x 201 pixels)",
        default=0, min=0, max=16384, subtype="PIXEL")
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
                               default=0, min=0, max=64)
    box_max_depth: IntProperty(name="Max Depth", description="Deepest tree level drawn",
                               default=64, min=0, max=64)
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


def build_parameters(settings):
    """kdcast.KdTree keyword arguments from the settings."""
    return dict(traversal_cost=settings.traversal_cost,
                intersection_cost=settings.intersection_cost,
                empty_bonus=settings.empty_bonus,
                max_depth=settings.max_depth or None, clip=settings.clip,
                threads=thread_count(settings))


def thread_count(settings):
    """kdcast's threads argument: None means all cores."""
    return settings.threads or None


CLASSES = (KDCAST_PG_settings,)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.kdcast = PointerProperty(type=KDCAST_PG_settings)


def unregister():
    del bpy.types.Scene.kdcast
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
