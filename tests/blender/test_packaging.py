"""Packaging: bl_info for 3.4, a valid 4.2+ extension manifest, the bundled native module."""

import ast
import json
import os
import subprocess
import sys
import tomllib
import zipfile

import bpy
import pytest

import build_addon_zip

ADDON = build_addon_zip.ADDON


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


def test_zip_holds_the_addon_and_the_native_module(addon, tmp_path):
    out = build_addon_zip.build_zip(str(tmp_path / "kdcast_addon.zip"))
    names = zipfile.ZipFile(out).namelist()
    assert "kdcast_blender/__init__.py" in names
    assert "kdcast_blender/blender_manifest.toml" in names
    assert "kdcast_blender/operators/preview.py" in names
    assert any(n.startswith("kdcast_blender/_vendor/kdcast/_kdcast") and n.endswith(".so")
               for n in names), "native module not bundled: run build_addon_zip.py --vendor-only"
    assert not [n for n in names if "__pycache__" in n or n.endswith(".gitignore")]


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


def test_zip_installs_and_enables_in_a_fresh_blender(addon, tmp_path):
    """Legacy add-on install on 3.4, extension install on 4.2+, in throw-away user folders."""
    out = build_addon_zip.build_zip(str(tmp_path / "kdcast_addon.zip"))
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "install_zip_check.py")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"),
               BLENDER_USER_SCRIPTS=str(tmp_path / "user" / "scripts"),
               BLENDER_USER_CONFIG=str(tmp_path / "user" / "config"))
    if bpy.app.binary_path and os.path.basename(bpy.app.binary_path).startswith("blender"):
        command = [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1",
                   "-P", script, "--", out]
    else:  # the bpy wheel: a fresh Python importing bpy
        command = [sys.executable, script, out]
    run = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    lines = [line for line in run.stdout.splitlines() if line.startswith("INSTALL_RESULT ")]
    assert run.returncode == 0 and lines, run.stdout[-2000:] + run.stderr[-2000:]
    result = json.loads(lines[0][len("INSTALL_RESULT "):])
    assert result["module"].startswith(str(tmp_path))  # the installed copy, not the checkout
    assert result["native"].startswith(str(tmp_path))  # with its bundled native module
    # A tree over the factory scene's cube (12 triangles); its node count is the SAH's business.
    assert result["triangles"] == 12 and result["nodes"] >= 1 and result["registered"]
    assert not result["registered_after_disable"]
