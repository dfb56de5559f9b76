"""What the headless entry points (kdcast_run.py, kdcast_scaling.py) share.

They drive the add-on only through its public surface: ``bpy.ops.kdcast.*``, the Scene settings
``scene.kdcast``, ``kdcast_blender.session.state()``, ``kdcast_blender.report`` and the image
datablock "kdcast Preview".
"""

import importlib
import math
import os
import sys

import bpy
import numpy as np

SCRIPTS = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(SCRIPTS)
if SCRIPTS not in sys.path:
    sys.path.insert(0, SCRIPTS)

import addon_loader  # noqa: E402  (needs the path above)
from png_file import write_png  # noqa: E402

PREVIEW_IMAGE_NAME = "kdcast Preview"
SHADING_SETTINGS = {"simple": "SIMPLE", "shadows": "SHADOWS", "brdf": "BRDF"}


class HeadlessError(Exception):
    """A failure the script reports in one line and exits non-zero for."""


def script_arguments(argv=None):
    """The arguments after Blender's own, i.e. after the first "--"."""
    argv = sys.argv if argv is None else argv
    return argv[argv.index("--") + 1:] if "--" in argv else []


def load_addon():
    """Register the add-on from this checkout; returns the kdcast_blender package."""
    try:
        return addon_loader.load_addon(REPO)
    except Exception as exc:
        raise HeadlessError("cannot load the kdcast add-on from {}: {}: {}".format(
            os.path.join(REPO, "addon"), type(exc).__name__, exc)) from exc


def addon_module(name):
    """A submodule of the loaded add-on, e.g. addon_module("report")."""
    return importlib.import_module("{}.{}".format(addon_loader.PACKAGE, name))


def require_native():
    """Fail early, with the add-on's own explanation, when the native module does not import."""
    native = addon_module("native")
    if native.load() is None:
        raise HeadlessError("the native kdcast module does not import in Blender's Python: {}\n"
                            "Run scripts/setup.sh (it builds kdcast and bundles it into addon/_vendor)"
                            .format(native.error()))
    return native.load()


def run_operator(name, **properties):
    """Call bpy.ops.kdcast.<name>(); an error report or a cancel becomes a HeadlessError."""
    operator = getattr(bpy.ops.kdcast, name)
    try:
        result = operator("EXEC_DEFAULT", **properties)
    except RuntimeError as exc:  # bpy.ops turns an operator's ERROR report into RuntimeError
        message = str(exc).strip()
        message = message[len("Error: "):] if message.startswith("Error: ") else message
        raise HeadlessError("kdcast.{} failed: {}".format(name, message)) from exc
    if "FINISHED" not in result:
        raise HeadlessError("kdcast.{} did not finish ({})".format(name, ", ".join(sorted(result))))
    return result


def configure(scene, *, shading="simple", smooth=False, width=640, height=480, region_size=0,
              threads=0):
    """Put the run's choices into the add-on's Scene settings (and the render size, for the camera)."""
    if shading not in SHADING_SETTINGS:
        raise HeadlessError("unknown shading {!r}: use one of {}".format(
            shading, ", ".join(SHADING_SETTINGS)))
    if width < 1 or height < 1:
        raise HeadlessError("width and height must be positive, got {} x {}".format(width, height))
    if region_size < 0:
        raise HeadlessError("region size must be 0 (full frame) or positive, got {}".format(region_size))
    settings = scene.kdcast
    settings.shading = SHADING_SETTINGS[shading]
    settings.smooth_normals = smooth
    settings.resolution_x, settings.resolution_y = width, height
    settings.region_size = region_size
    settings.threads = threads
    settings.view = "CAMERA"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    return settings


def traced_pixels(settings):
    """Pixels one preview traces: the full frame, or the centred square clipped to the frame."""
    if settings.region_size == 0:
        return settings.resolution_x * settings.resolution_y
    return min(settings.region_size, settings.resolution_x) * min(settings.region_size,
                                                                settings.resolution_y)


def render(settings, accelerator):
    """One preview render through `accelerator` ('KDTREE' or 'BRUTE'); returns its seconds."""
    settings.accelerator = accelerator
    run_operator("render_preview")
    state = session_state()
    seconds = state.render_seconds_kdtree if accelerator == "KDTREE" else state.render_seconds_brute
    if seconds is None:
        raise HeadlessError("the preview render recorded no time for {}".format(accelerator))
    return seconds


def session_state():
    return addon_module("session").state()


# kdcast.render hands out 16 x 16 pixel tiles to its threads: a probe needs a few per thread.
RENDER_TILE = 16


def thread_total(settings):
    return settings.threads or os.cpu_count() or 1


def estimate_brute_seconds(settings):
    """Seconds a full brute-force frame would take, from a small centred probe render.

    The linear list tests every triangle for every primary ray, so its cost per ray hardly
    depends on where the ray goes: a probe scaled by the pixel count is a fair estimate. The probe
    covers two tiles per thread so it runs as parallel as the full frame. Its numbers are then
    removed from the session so the report never mistakes them for a measured frame.
    Returns (estimate, probe_pixels, probe_seconds).
    """
    full_pixels = traced_pixels(settings)
    side = RENDER_TILE * math.ceil(math.sqrt(2 * thread_total(settings)))
    side = min(side, settings.resolution_x, settings.resolution_y)
    saved_region = settings.region_size
    if saved_region:
        side = min(side, saved_region)
    settings.region_size = side
    try:
        probe_pixels = traced_pixels(settings)
        probe_seconds = render(settings, "BRUTE")
    finally:
        settings.region_size = saved_region
        state = session_state()
        state.fps_brute = state.render_seconds_brute = None
    return probe_seconds * full_pixels / probe_pixels, probe_pixels, probe_seconds


def preview_rgb():
    """The "kdcast Preview" image as float (height, width, 3), row 0 at the bottom."""
    image = bpy.data.images.get(PREVIEW_IMAGE_NAME)
    if image is None:
        raise HeadlessError("the preview render left no '{}' image".format(PREVIEW_IMAGE_NAME))
    width, height = image.size
    pixels = np.empty(width * height * image.channels, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(height, width, image.channels)[..., :3]


def save_preview_png(path):
    return write_png(path, preview_rgb(), bottom_up=True)
