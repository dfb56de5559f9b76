"""Install the add-on zip the way a user does, then use it on the factory scene; prints one JSON line.

Run by test_packaging.py in a fresh process with BLENDER_USER_* pointing at a throw-away folder:
Blender 3.4 `blender -b -P this -- ZIP OUT` installs it as a legacy add-on (Preferences > Add-ons >
Install), a bpy 4.2+ wheel `python this ZIP OUT` as an extension from disk (Get Extensions > Install
from Disk: bpy.ops.extensions.package_install_files). Then, like a user's first clicks: Build Tree,
Ray-cast Preview, Show Bounding Boxes, Write Report (its JSON and Markdown into OUT), disable.
What each left behind is measured here and judged by the test.
"""

import json
import math
import os
import sys

import bpy  # first: the bpy wheel only puts addon_utils on sys.path on import

import addon_utils  # noqa: E402

PREVIEW_SIZE = (64, 48)


def install(zip_path):
    """Install and enable the zip; the add-on's module name."""
    if bpy.app.version >= (4, 2, 0):
        bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                 enable_on_install=True)
        return "bl_ext.user_default.kdcast"
    bpy.ops.preferences.addon_install(filepath=zip_path)
    addon_utils.enable("kdcast_blender", default_set=True)
    return "kdcast_blender"


def preview_summary():
    """Size and pixel statistics of the "kdcast Preview" image (None when it does not exist)."""
    image = bpy.data.images.get("kdcast Preview")
    if image is None:
        return None
    width, height = image.size
    pixels = [0.0] * (width * height * image.channels)
    image.pixels.foreach_get(pixels)  # a list, not numpy: the check leans on nothing but bpy
    channels = image.channels

    def rgb(x, y):
        start = (y * width + x) * channels
        return pixels[start:start + 3]

    colours = [pixels[i:i + 3] for i in range(0, len(pixels), channels)]
    corner = rgb(0, 0)
    return {"size": [width, height], "finite": all(math.isfinite(v) for v in pixels),
            "min": min(pixels), "max": max(pixels),
            "centre": rgb(width // 2, height // 2), "corner": corner,
            "differs_from_corner": sum(c != corner for c in colours) / len(colours)}


def boxes_summary():
    collection = bpy.data.collections.get("kdcast Boxes")
    if collection is None:
        return None
    return {"objects": sorted(o.name for o in collection.objects),
            "boxes": sum(len(o.data.vertices) for o in collection.objects) // 8}


def main(zip_path, out):
    module_name = install(zip_path)
    module = sys.modules[module_name]
    scene = bpy.context.scene
    settings = scene.kdcast
    settings.resolution_x, settings.resolution_y = PREVIEW_SIZE
    results = {"module": module.__file__, "native": module.native.load()._kdcast.__file__,
               "registered": hasattr(bpy.types.Scene, "kdcast"),
               "scene_objects": sorted(o.name for o in scene.objects)}
    json_path, markdown_path = os.path.join(out, "report.json"), os.path.join(out, "report.md")
    operators = (("build_tree", bpy.ops.kdcast.build_tree, {}),
                 ("render_preview", bpy.ops.kdcast.render_preview, {}),
                 ("show_boxes", bpy.ops.kdcast.show_boxes, {}),
                 ("write_report", bpy.ops.kdcast.write_report,
                  {"json_path": json_path, "markdown_path": markdown_path}))
    for name, operator, arguments in operators:
        try:
            results[name] = sorted(operator(**arguments))
        except RuntimeError as exc:  # an operator's ERROR report
            results[name] = str(exc)
    stats = module.session.state().stats
    results.update(nodes=stats.get("nodes"), triangles=stats.get("triangles"),
                   leaves=stats.get("leaves"), preview=preview_summary(), boxes=boxes_summary())
    text = bpy.data.texts.get("kdcast Report")
    results["report_text"] = text.as_string() if text else None
    for key, path in (("report_json", json_path), ("report_markdown", markdown_path)):
        results[key] = open(path).read() if os.path.isfile(path) else None
    addon_utils.disable(module_name)
    results["registered_after_disable"] = hasattr(bpy.types.Scene, "kdcast")
    print("INSTALL_RESULT " + json.dumps(results))


main(*sys.argv[-2:])
