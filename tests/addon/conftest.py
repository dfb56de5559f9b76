"""The add-on's bpy-free modules, tested with plain pytest in .venv (no Blender, no bpy).

``addon/`` is imported as the package ``kdcast_addon`` without running its ``__init__.py`` (which
registers Blender classes), and ``bpy`` is made unimportable, so a module that needs Blender
fails here instead of passing by accident.
"""

import os
import sys
import types

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ADDON = os.path.join(REPO, "addon")
PACKAGE = "kdcast_addon"

# Modules of addon/ that must run without Blender.
BPY_FREE = ("background", "build_params", "camera", "cost_view", "errors", "memory_guard", "native",
            "instanced_arrays", "readable", "render_job", "scene_arrays", "tone_curve", "tree_boxes",
            "tree_build")


def _install_package():
    package = types.ModuleType(PACKAGE)
    package.__path__ = [ADDON]
    package.__file__ = os.path.join(ADDON, "__init__.py")
    sys.modules[PACKAGE] = package
    for name in ("bpy", "bmesh", "bpy_extras", "mathutils"):
        sys.modules[name] = None  # "import bpy" now raises ImportError


_install_package()


@pytest.fixture(scope="session")
def kdcast():
    import kdcast as module
    return module
