"""The add-on's operators (``bpy.ops.kdcast.*``): one module per button, holding only the operator
classes. Each calls the add-on module that holds its logic:

    build.py    Build Tree                   -> scene_tree.py (tree_build.py, build_params.py)
    preview.py  Ray-cast Preview             -> preview.py (render_job.py, preview_image.py)
    boxes.py    Show / Clear Bounding Boxes  -> boxes.py (tree_boxes.py)
    pick.py     Select Triangle              -> pick.py
    collide.py  Detect Collisions / Clear    -> collisions.py
    report.py   Write Report                 -> report.py
    cost.py     Cost View's explanations     -> cost_view.py
"""

import bpy

from . import boxes, build, collide, cost, pick, preview, report

_MODULES = (build, preview, boxes, pick, collide, report, cost)
CLASSES = tuple(cls for module in _MODULES for cls in module.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
