"""Packaging: bl_info for 3.4, a valid 4.2+ extension manifest, a native module per CPython, and the
zip installed and used the way a user does (legacy add-on in 3.4, extension from disk in 4.2+)."""

import ast
import importlib.machinery
import json
import os
import subprocess
import sys
import tomllib
import zipfile

import bpy
import pytest

import build_addon_zip
import native_builds

ADDON = build_addon_zip.ADDON
HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.fixture(scope="module")
def addon_zip(tmp_path_factory):
    """The zip build_addon_zip.py writes, from the add-on and its bundled modules as they are."""
    return build_addon_zip.build_zip(str(tmp_path_factory.mktemp("zip") / "kdcast_addon.zip"))


def bl_info():
    tree = ast.parse(open(os.path.join(ADDON, "__init__.py")).read())
    node = next(n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "bl_info")
    return ast.literal_eval(node.value)


def manifest():
    with open(os.path.join(ADDON, "blender_manifest.toml"), "rb") as handle:
        return tomllib.load(handle)


def test_manifest_and_bl_info_agree():
    info, meta = bl_info(), manifest()
    assert meta["schema_version"] == "1.0.0" and meta["id"] == "kdcast"
    assert meta["type"] == "add-on" and meta["platforms"] == ["linux-x64"]
    assert meta["blender_version_min"] == "4.2.0"
    assert meta["version"] == ".".join(map(str, info["version"]))
    assert info["blender"] == (3, 4, 0) and info["name"] == meta["name"]


def test_manifest_passes_blenders_validator():
    if bpy.app.version < (4, 2, 0):
        pytest.skip("Blender {} has no extension validator".format(bpy.app.version_string))
    scripts = bpy.utils.system_resource("SCRIPTS")
    tool = os.path.join(scripts, "addons_core", "bl_pkg", "cli", "blender_ext.py")
    assert os.path.isfile(tool), tool
    run = subprocess.run([sys.executable, tool, "validate", ADDON], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr


def test_zip_holds_the_addon_and_a_native_module_per_python(addon, addon_zip):
    names = zipfile.ZipFile(addon_zip).namelist()
    assert "kdcast_blender/__init__.py" in names
    assert "kdcast_blender/blender_manifest.toml" in names
    assert "kdcast_blender/operators/preview.py" in names
    modules = [n for n in names if n.startswith("kdcast_blender/_vendor/kdcast/_kdcast")]
    assert sorted(build_addon_zip.python_of(n) for n in modules) == list(native_builds.SUPPORTED), \
        "native modules bundled: {} (run build_addon_zip.py --vendor-only)".format(modules)
    assert all(n.endswith("-x86_64-linux-gnu.so") for n in modules)  # the manifest's linux-x64
    assert not [n for n in names if "__pycache__" in n or n.endswith(".gitignore")]


@pytest.mark.parametrize("version", native_builds.SUPPORTED)
def test_each_bundled_module_imports_and_traces_like_brute_force(version, addon_zip, tmp_path):
    """Every Python's module from the zip, imported by that Python (3.12 has no bpy to test it in)."""
    python = native_builds.existing_build_python(version)
    assert python, "no Python {} with numpy (.venv or build/venv-{}): run scripts/setup.sh".format(
        version, version)
    zipfile.ZipFile(addon_zip).extractall(tmp_path)
    run = subprocess.run([python, os.path.join(HERE, "bundled_module_check.py"),
                          str(tmp_path / "kdcast_blender")], capture_output=True, text=True,
                         timeout=120)
    lines = [line for line in run.stdout.splitlines() if line.startswith("MODULE_RESULT ")]
    assert run.returncode == 0 and lines, run.stdout[-2000:] + run.stderr[-2000:]
    result = json.loads(lines[0][len("MODULE_RESULT "):])
    assert result["python"] == version
    assert result["module"].startswith(str(tmp_path))
    assert result["suffix"] == ".cpython-{}-x86_64-linux-gnu.so".format(version.replace(".", ""))
    assert result["nodes"] > 1 and result["hits"] > 100  # a real tree, rays that hit it
    assert result["same_as_brute_force"]
def test_the_bundled_copy_is_the_one_in_use(addon, kdcast):
    assert kdcast.__name__ == "kdcast_blender._vendor.kdcast"
    assert "kdcast" not in sys.modules or sys.modules["kdcast"] is not kdcast


def test_vendor_folder_is_ignored_by_git():
    with open(os.path.join(ADDON, ".gitignore")) as handle:
        assert "_vendor/" in handle.read().split()


def test_missing_native_module_is_a_clear_message(addon, monkeypatch):
    monkeypatch.setattr(addon.native, "_module", None)
    monkeypatch.setattr(addon.native, "_error", None)
    monkeypatch.setattr(addon.native, "_try_import", lambda: (None, "kdcast not built (test)"))
    assert addon.native.error() == "kdcast not built (test)"
    with pytest.raises(RuntimeError, match="kdcast not built"):
        bpy.ops.kdcast.build_tree()


def test_a_python_without_a_module_is_told_which_pythons_are_bundled(addon, monkeypatch):
    """What a Blender on an unsupported Python (say 3.14) shows instead of a traceback."""
    def no_module(name):
        raise ImportError("No module named {!r} (test)".format(name))
    monkeypatch.setattr(addon.native.importlib, "import_module", no_module)
    module, message = addon.native._try_import()
    assert module is None
    version = "{}.{}".format(*sys.version_info[:2])
    assert "for Python {}".format(version) in message
    assert "carries it for Python " + ", ".join(native_builds.SUPPORTED) in message
    assert "build_addon_zip.py" in message


def test_zip_installs_and_works_in_a_fresh_blender(addon, addon_zip, tmp_path):
    """Legacy add-on install on 3.4, extension install from disk on 4.2+, in throw-away user
    folders; then Build Tree, Ray-cast Preview, Show Bounding Boxes and Write Report on the
    factory scene, and disable."""
    out = tmp_path / "out"
    out.mkdir()  # Write Report refuses a folder that does not exist
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"),
               BLENDER_USER_SCRIPTS=str(tmp_path / "user" / "scripts"),
               BLENDER_USER_CONFIG=str(tmp_path / "user" / "config"))
    script = os.path.join(HERE, "install_zip_check.py")
    if bpy.app.binary_path and os.path.basename(bpy.app.binary_path).startswith("blender"):
        command = [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1",
                   "-P", script, "--", addon_zip, str(out)]
    else:  # the bpy wheel: a fresh Python importing bpy
        command = [sys.executable, script, addon_zip, str(out)]
    run = subprocess.run(command, env=env, capture_output=True, text=True, timeout=180)
    lines = [line for line in run.stdout.splitlines() if line.startswith("INSTALL_RESULT ")]
    assert run.returncode == 0 and lines, run.stdout[-3000:] + run.stderr[-3000:]
    result = json.loads(lines[0][len("INSTALL_RESULT "):])
    assert result["module"].startswith(str(tmp_path / "user"))  # the installed copy, not the checkout
    assert result["native"].startswith(str(tmp_path / "user"))  # with its bundled native module
    assert result["native"].endswith(importlib.machinery.EXTENSION_SUFFIXES[0])  # for this Python
    assert result["registered"] and not result["registered_after_disable"]
    assert {"Cube", "Camera", "Light"} <= set(result["scene_objects"])  # the factory scene
    for operator in ("build_tree", "render_preview", "show_boxes", "write_report"):
        assert result[operator] == ["FINISHED"], (operator, result[operator])

    # A tree over the factory cube (12 triangles); its node count is the SAH's business.
    nodes = result["nodes"]
    assert result["triangles"] == 12 and nodes >= 1 and 1 <= result["leaves"] <= nodes

    preview = result["preview"]
    assert preview and preview["size"] == [64, 48] and preview["finite"]
    assert 0.0 <= preview["min"] and preview["max"] <= 2.0
    # The camera looks at the cube: it covers the centre and a good part of the frame, and is
    # shaded differently from the background in the corner.
    assert preview["centre"] != preview["corner"]
    assert 0.05 < preview["differs_from_corner"] < 0.95

    boxes = result["boxes"]
    assert boxes and boxes["objects"] and boxes["boxes"] == nodes  # every node, depths 0-64

    report = json.loads(result["report_json"])
    assert report["triangles"] == 12 and report["nodes"] == nodes
    assert report["leaves"] == result["leaves"] and report["fps_kdtree"] > 0
    assert report["blender_version"] == bpy.app.version_string
    markdown = result["report_markdown"]
    assert "| triangles | 12 |" in markdown and "| nodes | {} |".format(nodes) in markdown
    assert result["report_text"].strip() == markdown.strip()
