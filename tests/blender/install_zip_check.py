"""Install the add-on zip into throw-away user folders, enable it, build a tree, disable it.

Run by test_packaging.py in a fresh process (Blender 3.4: `blender -b -P this -- ZIP`; bpy wheel:
`python this ZIP`), with BLENDER_USER_* pointing at a temporary folder. Prints one JSON line.
"""

import json
import sys

import bpy  # first: the bpy wheel only puts addon_utils on sys.path on import

import addon_utils  # noqa: E402


def main(zip_path):
    if bpy.app.version >= (4, 2, 0):
        bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                 enable_on_install=True)
        module_name = "bl_ext.user_default.kdcast"
    else:
        bpy.ops.preferences.addon_install(filepath=zip_path)
        module_name = "kdcast_blender"
        addon_utils.enable(module_name, default_set=True)
    module = sys.modules[module_name]
    bpy.ops.kdcast.build_tree()
    result = {"module": module.__file__, "native": module.native.load().__file__,
              "nodes": module.session.state().stats.get("nodes"),
              "triangles": module.session.state().stats.get("triangles"),
              "registered": hasattr(bpy.types.Scene, "kdcast")}
    addon_utils.disable(module_name)
    result["registered_after_disable"] = hasattr(bpy.types.Scene, "kdcast")
    print("INSTALL_RESULT " + json.dumps(result))


main(sys.argv[-1])
