"""kdcast: SAH kd-tree ray casting inside Blender (preview, boxes, picking, collisions, report).

Legacy add-on for Blender 3.4 (``bl_info``) and extension for 4.2+ (``blender_manifest.toml``).
This file only registers; the work lives in the submodules.
"""

bl_info = {
    "name": "kdcast",
    "author": "kdcast team",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D Viewport > Sidebar > Kd-tree",
    "description": "SAH kd-tree ray casting: preview render, tree boxes, triangle picking, "
                   "collision detection and a statistics report",
    "category": "3D View",
}

from . import box_drawing, collisions, cost_legend, operators, props, session, ui  # noqa: E402  (bl_info first for 3.4)

# Registration order: settings first (operators and panels read them), then the operators, the
# live-collision handlers, the boxes' draw handler, the panels (and the Cost View legend's
# icons) and the session's file-load handler.
_MODULES = (props, operators, collisions, box_drawing, ui, cost_legend, session)


def register():
    for module in _MODULES:
        module.register()


def unregister():
    for module in reversed(_MODULES):
        module.unregister()
