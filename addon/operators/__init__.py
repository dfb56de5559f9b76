"""The add-on's operators (``bpy.ops.kdcast.*``), one module per task."""

import bpy

from . import boxes, build, collide, pick, preview, report

_MODULES = (build, preview, boxes, pick, collide, report)
CLASSES = tuple(cls for module in _MODULES for cls in module.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    collide.register()  # follows live mode across file loads
    boxes.register()  # draws the boxes in their depth colours


def unregister():
    boxes.unregister()
    collide.unregister()  # the live-collision handler goes with its operator
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
