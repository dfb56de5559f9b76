"""Find and import the native ``kdcast`` module, and say clearly why when it cannot be used.

The add-on prefers its bundled copy (``_vendor/kdcast``, imported under this package's name so it
never clashes with another add-on's or the user's ``kdcast``) and falls back to a plain
``import kdcast`` (a developer checkout with the module installed in Blender's Python).
"""

import importlib
import os
import re
import sys

# What each add-on feature needs from the native module (names from the API contracts).
FEATURES = {
    "tree": ("KdTree", "BruteForce"),
    "render": ("Scene", "render", "Cancelled"),
    "collide": ("collide",),
    "report": ("sweep_steps",),
}


class NativeUnavailable(RuntimeError):
    """The native module is missing, was built for another Python, or lacks a feature."""


_module = None
_error = None


def _python_tag():
    return "cp{}{}".format(*sys.version_info[:2])


def bundled_pythons():
    """The CPython versions the bundled copy has a native module for, e.g. ["3.11", "3.13"]."""
    folder = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_vendor", "kdcast")
    found = set()
    for name in os.listdir(folder) if os.path.isdir(folder) else ():
        match = re.match(r"_kdcast\.cpython-3(\d+)-", name)
        if match:
            found.add((3, int(match.group(1))))
    return ["{}.{}".format(*version) for version in sorted(found)]


def _try_import():
    errors = []
    candidates = []
    if __package__:
        candidates.append(("bundled copy", __package__ + "._vendor.kdcast"))
    candidates.append(("installed module", "kdcast"))
    for label, name in candidates:
        try:
            module = importlib.import_module(name)
        except ImportError as exc:  # includes a .so built for another Python version
            errors.append("{} ({}): {}".format(label, name, exc))
            continue
        # A legacy install of this add-on in a folder named "kdcast" would shadow the module.
        if not hasattr(module, "KdTree"):
            errors.append("{} ({}) at {} is not the native module".format(
                label, name, getattr(module, "__file__", "?")))
            continue
        return module, None
    bundled = bundled_pythons()
    carried = ("this add-on carries it for Python " + ", ".join(bundled) if bundled
               else "this add-on carries no build of it")
    message = ("The kdcast native module could not be loaded for Python {} ({}): {}. Build and "
               "bundle it for this Python with 'python blender_scripts/build_addon_zip.py "
               "--vendor-only' (one module per supported Python). Details: {}").format(
                   ".".join(map(str, sys.version_info[:3])), _python_tag(), carried,
                   "; ".join(errors))
    return None, message


def load():
    """The native module, or None; remembers the outcome (see ``error()``)."""
    global _module, _error
    if _module is None:
        _module, _error = _try_import()
    return _module


def error():
    """Why the native module is unavailable (a sentence for the UI), or None."""
    load()
    return _error


def missing_features(feature):
    module = load()
    if module is None:
        return list(FEATURES[feature])
    return [name for name in FEATURES[feature] if not hasattr(module, name)]


def require(feature="tree"):
    """The native module, checked to provide ``feature``; raises NativeUnavailable otherwise."""
    module = load()
    if module is None:
        raise NativeUnavailable(_error)
    missing = missing_features(feature)
    if missing:
        raise NativeUnavailable(
            "This kdcast build ({}) has no {}: the '{}' feature is not built into the native "
            "module yet".format(getattr(module, "__file__", "?"), ", ".join(missing), feature))
    return module


def describe():
    """One line for the panel: where the module came from, or the error."""
    module = load()
    if module is None:
        return _error
    return "kdcast {} from {}".format(getattr(module, "__version__", "?"),
                                      getattr(module, "__file__", "?"))
