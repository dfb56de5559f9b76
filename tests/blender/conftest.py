"""Shared set-up for the add-on tests: with a bpy wheel (`python -m pytest tests/blender`) or
inside Blender (`blender -b --factory-startup --python-exit-code 1 -P tests/blender/run_in_blender.py`).

- The add-on is loaded from the checkout once per session and unregistered at the end (bpy 4.5
  hangs at exit otherwise).
- The bundled native module for the running Python (addon/_vendor/kdcast holds one per CPython) is
  refreshed from this Python's kdcast install, else .venv's, when the two differ, unless
  KDCAST_TEST_NO_VENDOR=1 (then the bundle is tested as it is).
- Every test gets an empty scene and runs under a hard timeout (KDCAST_TEST_TIMEOUT seconds,
  default 120): a hung test dumps its traceback and ends the process instead of blocking CI.
"""

import faulthandler
import fcntl
import filecmp
import os
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "blender_scripts"))

import bpy  # noqa: E402

import addon_loader  # noqa: E402
import build_addon_zip  # noqa: E402

TIMEOUT = float(os.environ.get("KDCAST_TEST_TIMEOUT", "120"))


def _refresh_vendor():
    """Bundle this Python's current kdcast build (its own install, else .venv's), so the tests
    never run a stale native module; the modules bundled for other Pythons stay as they are."""
    if os.environ.get("KDCAST_TEST_NO_VENDOR") == "1":
        return
    try:
        source = build_addon_zip.find_kdcast()
    except SystemExit:
        return  # nothing built: the tests that need kdcast fail with the add-on's message
    module = build_addon_zip.own_module(source)
    if module is None:
        return  # .venv's build is for another Python: keep the bundled one
    with open("/tmp/kdcast-vendor.lock", "w") as lock:  # bpy and Blender runs may overlap
        fcntl.flock(lock, fcntl.LOCK_EX)
        bundled = build_addon_zip.own_module(build_addon_zip.BUNDLED)
        if bundled is None or not filecmp.cmp(module, bundled, shallow=False):
            build_addon_zip.vendor_package(source)


_timeout_stream = None  # where a timed-out test's traceback goes: the real stderr, not pytest's capture


def pytest_configure(config):
    global _timeout_stream
    _refresh_vendor()
    capture = config.pluginmanager.getplugin("capturemanager")
    try:
        fd = capture._global_capturing.err.targetfd_save  # stderr before pytest captured it
    except AttributeError:
        fd = 2
    _timeout_stream = os.fdopen(os.dup(fd), "w")


def pytest_report_header(config):
    return "bpy {} ({})".format(bpy.app.version_string, sys.executable)


_exit_status = None


def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


def pytest_unconfigure(config):
    # With a bpy wheel (no Blender binary), leave without C++ static destructors: bpy 4.5's
    # delayed-close thread can make its GlobalState destructor wait forever at exit, after every
    # test has passed (seen in the bpy-4.5 suite). Inside Blender, Blender exits as it likes.
    if _exit_status is not None and not bpy.app.binary_path:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status)


@pytest.fixture(scope="session", autouse=True)
def addon():
    module = addon_loader.load_addon()
    yield module
    addon_loader.unload_addon()


@pytest.fixture(autouse=True)
def _timeout():
    faulthandler.dump_traceback_later(TIMEOUT, exit=True, file=_timeout_stream or sys.stderr)
    yield
    faulthandler.cancel_dump_traceback_later()


def _empty_scene(addon):
    from kdcast_blender import collisions
    collisions.set_live(False)
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.curves, bpy.data.materials,
                       bpy.data.cameras, bpy.data.lights, bpy.data.collections,
                       bpy.data.images, bpy.data.texts, bpy.data.node_groups):
        if len(collection):
            bpy.data.batch_remove(list(collection))
    scene = bpy.context.scene
    settings = scene.kdcast
    for prop in settings.bl_rna.properties:
        if prop.identifier not in {"rna_type", "name"}:
            settings.property_unset(prop.identifier)
    scene.camera = None
    addon.session.reset()
    return scene


@pytest.fixture(autouse=True)
def scene(addon):
    """An empty scene (no objects, materials, images, texts) and default kdcast settings."""
    scene = _empty_scene(addon)
    yield scene
    _empty_scene(addon)


@pytest.fixture
def kdcast(addon):
    """The native module the add-on uses; fails (not skips) when it cannot be imported."""
    module = addon.native.load()
    if module is None:
        pytest.fail(addon.native.error())
    return module


def require_feature(addon, feature):
    """Fail clearly when the native module lacks what a test needs (never skip silently)."""
    missing = addon.native.missing_features(feature)
    if missing:
        pytest.fail("kdcast native module lacks {} (feature '{}'): {}".format(
            ", ".join(missing), feature, addon.native.describe()))
