"""Bundle the native kdcast module into the add-on and zip it for installation.

    python blender_scripts/build_addon_zip.py [--out dist/kdcast_addon.zip]
    python blender_scripts/build_addon_zip.py --vendor-only     # only fill addon/_vendor/kdcast

The kdcast package comes from the running Python (if it has one) or the checkout's .venv. The zip
holds one folder, kdcast_blender/, that installs as a legacy add-on in Blender 3.4 (Preferences >
Add-ons > Install) and as an extension in 4.2+ (it carries blender_manifest.toml).
"""

import argparse
import glob
import importlib.util
import os
import shutil
import sys
import zipfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(REPO, "addon")
VENDOR = os.path.join(ADDON, "_vendor")
ZIP_FOLDER = "kdcast_blender"  # not "kdcast": that name belongs to the native module
SKIP = shutil.ignore_patterns("__pycache__", "*.pyc", ".gitignore")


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


def vendor(source=None):
    """Copy the kdcast package into addon/_vendor/kdcast (replacing an older copy)."""
    source = source or find_kdcast()
    target = os.path.join(VENDOR, "kdcast")
    if os.path.isdir(target):
        shutil.rmtree(target)
    os.makedirs(VENDOR, exist_ok=True)
    init = os.path.join(VENDOR, "__init__.py")
    if not os.path.isfile(init):
        with open(init, "w") as handle:
            handle.write('"""Bundled native modules (copied here, never committed)."""\n')
    shutil.copytree(source, target, ignore=SKIP)
    return target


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
                        help="only copy the native module into addon/_vendor")
    parser.add_argument("--kdcast", help="folder of the kdcast package to bundle")
    args = parser.parse_args(argv)
    target = vendor(args.kdcast)
    print("bundled", target)
    if not args.vendor_only:
        print("wrote", build_zip(args.out))


if __name__ == "__main__":
    main(sys.argv[1:] if "--" not in sys.argv else sys.argv[sys.argv.index("--") + 1:])
