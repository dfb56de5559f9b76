"""Load the kdcast add-on straight from a checkout (tests, headless scripts, development).

    import sys; sys.path.insert(0, "<repo>/blender_scripts")
    import addon_loader
    addon = addon_loader.load_addon()   # imports <repo>/addon as package "kdcast_blender", registers
    addon_loader.import_addon()         # the import alone (its modules, nothing registered)
    ...
    addon_loader.unload_addon()         # unregisters (bpy 4.5 hangs at exit otherwise)
"""

import importlib.util
import os
import sys

PACKAGE = "kdcast_blender"
_registered = False


def default_repo_root():
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def import_addon(repo_root=None):
    """Import ``<repo_root>/addon`` as package ``kdcast_blender`` without registering it
    (idempotent)."""
    module = sys.modules.get(PACKAGE)
    if module is None:
        addon_dir = os.path.join(repo_root or default_repo_root(), "addon")
        init = os.path.join(addon_dir, "__init__.py")
        if not os.path.isfile(init):
            raise FileNotFoundError("No kdcast add-on at {}".format(addon_dir))
        spec = importlib.util.spec_from_file_location(PACKAGE, init,
                                                      submodule_search_locations=[addon_dir])
        module = importlib.util.module_from_spec(spec)
        sys.modules[PACKAGE] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[PACKAGE]
            raise
    return module


def load_addon(repo_root=None):
    """Import ``<repo_root>/addon`` as package ``kdcast_blender`` and register it (idempotent)."""
    global _registered
    module = import_addon(repo_root)
    if not _registered:
        module.register()
        _registered = True
    return module


def unload_addon():
    """Unregister the add-on if this loader registered it (idempotent)."""
    global _registered
    module = sys.modules.get(PACKAGE)
    if module is not None and _registered:
        _registered = False
        module.unregister()
