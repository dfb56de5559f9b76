"""One version: kdcast.__version__ in native/python/kdcast/__init__.py.

pyproject.toml reads it from there (scikit-build-core's regex provider). Blender reads the add-on's
version without running Python (3.4 parses bl_info with ast.literal_eval, 4.2+ reads the TOML
manifest), so those two stay literals, and this test keeps them equal to the one source.
"""

import ast
import os
import re
import tomllib

from conftest import ADDON, REPO

SOURCE = os.path.join(REPO, "native", "python", "kdcast", "__init__.py")


def source_version():
    # The pattern scikit-build-core's regex provider uses by default for a .py file.
    match = re.search(r"""(?im)^\s*__version__\s*=\s*['"]([^'"]+)['"]""", open(SOURCE).read())
    assert match, "no __version__ = '...' line in " + SOURCE
    return match.group(1)


def bl_info_version():
    tree = ast.parse(open(os.path.join(ADDON, "__init__.py")).read())
    node = next(n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "bl_info")
    return ast.literal_eval(node.value)["version"]


def test_pyproject_reads_the_version_from_the_package():
    with open(os.path.join(REPO, "native", "pyproject.toml"), "rb") as handle:
        pyproject = tomllib.load(handle)
    assert "version" not in pyproject["project"] and "version" in pyproject["project"]["dynamic"]
    provider = pyproject["tool"]["scikit-build"]["metadata"]["version"]
    assert provider["provider"] == "scikit_build_core.metadata.regex"
    assert os.path.join(REPO, "native", provider["input"]) == SOURCE


def test_the_addon_states_the_same_version():
    version = source_version()
    assert ".".join(map(str, bl_info_version())) == version
    with open(os.path.join(ADDON, "blender_manifest.toml"), "rb") as handle:
        assert tomllib.load(handle)["version"] == version


def test_the_built_module_is_that_version(kdcast):
    assert kdcast.__version__ == source_version()
