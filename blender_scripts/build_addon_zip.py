"""Build the native kdcast module for every supported CPython, bundle them in the add-on, zip it.

    python blender_scripts/build_addon_zip.py [--out dist/kdcast_addon.zip]
    python blender_scripts/build_addon_zip.py --vendor-only     # only fill addon/_vendor/kdcast
        --python 3.13        only this Python (repeatable; default: 3.11, 3.12 and 3.13); the
                             bundle then holds only the modules built in this run
        --skip-missing       leave out, with a warning, a Python this machine lacks (default: stop)
        --kdcast FOLDER      bundle this built kdcast package as it is, without building

Blender's releases run CPython 3.11 (4.1 - 5.0, so every 4.2+ extension Blender before 5.1) and 3.13
(5.1 and later); distributions' Blenders run their system Python: 3.11 for Debian 12's Blender 3.4.1,
3.12 or 3.13 elsewhere. (blender.org's own 3.4 - 4.0 builds run 3.10, which is not built here.)
A pybind11 module loads in one minor version only, so each gets its own build (native_builds.py:
incremental, same sources and flags), and the modules sit side by side in _vendor/kdcast/
(_kdcast.cpython-311-x86_64-linux-gnu.so, ...-312-..., ...-313-...): Python's import system picks
the file with its own suffix. The zip holds one folder, kdcast_blender/, that installs as a legacy
add-on in Blender 3.4 (Preferences > Add-ons > Install) and as an extension in 4.2+ (it carries
blender_manifest.toml).

Why not the manifest's `wheels`: Blender installs those for 4.2+ extensions only (the 3.4 add-on
would still need this copy), into one site-packages shared by every extension (where another
add-on's kdcast would clash with ours), and its extension docs ask for wheels taken unmodified from
PyPI, which kdcast is not on.
"""

import argparse
import glob
import importlib.machinery
import importlib.util
import os
import re
import shutil
import sys
import zipfile

import native_builds

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(REPO, "addon")
VENDOR = os.path.join(ADDON, "_vendor")
BUNDLED = os.path.join(VENDOR, "kdcast")
ZIP_FOLDER = "kdcast_blender"  # not "kdcast": that name belongs to the native module
SKIP = shutil.ignore_patterns("__pycache__", "*.pyc", ".gitignore")
MODULE = re.compile(r"_kdcast\.cpython-3(\d+)-[^/]*\.so$")


def python_of(module_file):
    """"3.13" for _kdcast.cpython-313-x86_64-linux-gnu.so; None for a name without a version."""
    match = MODULE.search(module_file)
    return "3." + match.group(1) if match else None


def bundled_modules(folder=BUNDLED):
    """{python version: module file} of the native modules in a kdcast package folder."""
    found = {}
    for path in glob.glob(os.path.join(folder, "_kdcast*.so")):
        found[python_of(path) or "?"] = path
    return dict(sorted(found.items()))


def own_module(folder):
    """The _kdcast module in `folder` that the running Python would import, or None."""
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = os.path.join(folder, "_kdcast" + suffix)
        if os.path.isfile(path):
            return path
    return None


def _is_native_package(folder):
    return (os.path.isfile(os.path.join(folder, "__init__.py"))
            and glob.glob(os.path.join(folder, "_kdcast*.so")))


def find_kdcast():
    """Folder of an installed kdcast package (running Python first, then .venv)."""
    spec = importlib.util.find_spec("kdcast")
    if spec is not None and spec.submodule_search_locations:
        for folder in spec.submodule_search_locations:
            if not folder.startswith(VENDOR) and _is_native_package(folder):
                return folder
    pattern = os.path.join(REPO, ".venv", "lib", "python3*", "site-packages", "kdcast")
    for folder in sorted(glob.glob(pattern)):
        if _is_native_package(folder):
            return folder
    raise SystemExit("build_addon_zip: no built kdcast module found in this Python or in "
                     "{}/.venv: run scripts/build_native.sh first".format(REPO))


def _fresh_vendor_folder():
    if os.path.isdir(BUNDLED):
        shutil.rmtree(BUNDLED)
    os.makedirs(BUNDLED)
    init = os.path.join(VENDOR, "__init__.py")
    if not os.path.isfile(init):
        with open(init, "w") as handle:
            handle.write('"""Bundled native modules (copied here, never committed)."""\n')


def vendor(wheels):
    """Fill addon/_vendor/kdcast from kdcast wheels (one per Python), replacing an older copy.

    The Python files are the same in every wheel (same sources); a difference means one wheel is
    stale, and stops the bundling rather than ship a module beside Python code it was not built
    with."""
    _fresh_vendor_folder()
    python_files = {}
    for wheel in wheels:
        with zipfile.ZipFile(wheel) as archive:
            for name in archive.namelist():
                if not name.startswith("kdcast/") or name.endswith("/"):
                    continue
                data = archive.read(name)
                if not name.endswith(".so"):
                    if python_files.setdefault(name, (data, wheel))[0] != data:
                        raise SystemExit("build_addon_zip: {} differs between {} and {}: rebuild "
                                         "them from one checkout".format(
                                             name, python_files[name][1], wheel))
                path = os.path.join(VENDOR, *name.split("/"))
                os.makedirs(os.path.dirname(path), exist_ok=True)
                with open(path, "wb") as handle:
                    handle.write(data)
    return BUNDLED


def vendor_package(source):
    """Copy one built kdcast package (e.g. .venv's) into addon/_vendor/kdcast: its Python files and
    its native module(s) replace the bundled ones; modules for other Pythons stay."""
    if not os.path.isdir(BUNDLED):
        _fresh_vendor_folder()
    elif os.path.samefile(source, BUNDLED):
        return BUNDLED  # already there (e.g. --kdcast addon/_vendor/kdcast)
    for name in os.listdir(BUNDLED):  # Python files only come from `source` (it may drop one)
        path = os.path.join(BUNDLED, name)
        if os.path.isfile(path) and not name.endswith(".so"):
            os.remove(path)
    shutil.copytree(source, BUNDLED, ignore=SKIP, dirs_exist_ok=True)
    return BUNDLED


def build_zip(out):
    out = os.path.abspath(out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
        for folder, dirs, files in os.walk(ADDON):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(files):
                if name.endswith(".pyc") or name == ".gitignore":
                    continue
                path = os.path.join(folder, name)
                archive.write(path, os.path.join(ZIP_FOLDER, os.path.relpath(path, ADDON)))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=os.path.join(REPO, "dist", "kdcast_addon.zip"),
                        help="zip to write (default: dist/kdcast_addon.zip)")
    parser.add_argument("--vendor-only", action="store_true",
                        help="only build and copy the native modules into addon/_vendor")
    parser.add_argument("--python", action="append", choices=native_builds.SUPPORTED,
                        help="build for this Python only (repeatable; default: all supported); the bundle "
                             "then holds only these")
    parser.add_argument("--skip-missing", action="store_true",
                        help="bundle the Pythons found and warn about the rest (default: stop)")
    parser.add_argument("--kdcast", help="folder of a built kdcast package to bundle, as it is")
    args = parser.parse_args(argv)
    if args.kdcast:
        vendor_package(args.kdcast)
    else:
        try:
            wheels = native_builds.build_all(args.python or native_builds.SUPPORTED,
                                             skip_missing=args.skip_missing)
        except native_builds.BuildError as exc:
            raise SystemExit("build_addon_zip: error: {}".format(exc)) from None
        if not wheels:
            raise SystemExit("build_addon_zip: error: no Python to build kdcast for")
        vendor(wheels.values())
    modules = bundled_modules()
    for version, path in modules.items():
        print("bundled Python {}: {}".format(version, os.path.relpath(path, REPO)))
    lacking = [v for v in native_builds.SUPPORTED if v not in modules]
    if lacking:
        print("build_addon_zip: warning: no module for Python {}: a Blender running it cannot use "
              "this add-on".format(", ".join(lacking)))
    if not args.vendor_only:
        print("wrote", build_zip(args.out))


if __name__ == "__main__":
    main(sys.argv[1:] if "--" not in sys.argv else sys.argv[sys.argv.index("--") + 1:])
