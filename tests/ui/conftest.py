"""The ui-3.4 suite: Debian's Blender 3.4.1 in a real window on Xvfb, driven with xdotool.

    .venv/bin/python -m pytest tests/ui          (scripts/test.sh runs it as the ui-3.4 suite)

One Blender window serves the whole session: it starts with the add-on zip from
blender_scripts/build_addon_zip.py installed into a throwaway user folder, and every test gets a
fresh scene in it. Screenshots of each step go to out/ui-3.4/ (KDCAST_UI_SHOTS to move them);
a failing test adds one of the moment it failed; Blender's console (blender.log) and the
harness's own notes (harness.log) end up there too. With KDCAST_UI_SCREENSHOTS=docs/ui the
tests that show the panel, the preview and the boxes also write the README's pictures there
(panel.png, preview.png, boxes.png). Needs Xvfb, xdotool and ImageMagick's import
(apt: xvfb xdotool imagemagick): the suite fails, never skips, when they are missing.
"""

import fcntl
import os
import shutil
import sys
import tempfile

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(REPO, "blender_scripts")
for folder in (HERE, SCRIPTS):
    if folder not in sys.path:
        sys.path.insert(0, folder)

from blender_window import BlenderWindow, missing_tools  # noqa: E402
from sidebar import Sidebar  # noqa: E402

SHOTS = os.environ.get("KDCAST_UI_SHOTS") or os.path.join(REPO, "out", "ui-3.4")


def blender_executable():
    return os.environ.get("KDCAST_BLENDER") or os.environ.get("BLENDER") or shutil.which("blender")


def build_zip(folder):
    """dist-style add-on zip with .venv's current native build bundled beside the modules the
    set-up bundled for the other Pythons (blender_scripts/build_addon_zip.py)."""
    import build_addon_zip
    with open("/tmp/kdcast-vendor.lock", "w") as lock:  # other suites may bundle at the same time
        fcntl.flock(lock, fcntl.LOCK_EX)
        build_addon_zip.vendor_package(build_addon_zip.find_kdcast())
        return build_addon_zip.build_zip(os.path.join(folder, "kdcast_addon.zip"))


@pytest.fixture(scope="session")
def window():
    missing = missing_tools()
    if missing:
        pytest.fail("the window tests need {0}: apt-get install {0}".format(" ".join(missing)))
    blender = blender_executable()
    if not blender:
        pytest.fail("no Blender: set KDCAST_BLENDER or put blender on PATH")
    workdir = tempfile.mkdtemp(prefix="kdcast-ui-")
    os.makedirs(SHOTS, exist_ok=True)
    win = BlenderWindow(blender, build_zip(workdir), workdir=workdir, shots=SHOTS)
    try:
        win.start()
        yield win
    finally:
        win.stop()
        for name in ("blender.log", "harness.log"):  # kept beside the screenshots
            if os.path.exists(os.path.join(workdir, name)):
                shutil.copy(os.path.join(workdir, name), os.path.join(SHOTS, name))
        shutil.rmtree(workdir, ignore_errors=True)


@pytest.fixture(scope="session")
def sidebar(window):
    """The sidebar with the Kd-tree tab open (pressing N and clicking the tab)."""
    bar = Sidebar(window)
    window.call("reset_scene", "the_scene")
    bar.open()
    return bar


@pytest.fixture
def shot(window, request):
    """shot("step") parks the pointer, waits for a still screen, saves it as
    out/ui-3.4/<test>-<step>.png and returns it (still=False: at once, pointer where it is)."""
    def take(step, still=True):
        if still:
            window.pointer_away()
        image = window.wait_until_still() if still else window.screenshot()
        name = request.node.name.replace("[", "-").replace("]", "")
        window.save(image, "{}-{}".format(name, step))
        return image
    return take


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    win = item.funcargs.get("window") if hasattr(item, "funcargs") else None
    if report.failed and win is not None and win.alive():
        try:
            name = item.name.replace("[", "-").replace("]", "")
            win.screenshot("FAILED-{}-{}".format(name, report.when))
        except Exception:
            pass
