"""What the headless entry points (kdcast_run.py, kdcast_scaling.py) share.

They drive the add-on through its public surface: ``bpy.ops.kdcast.*``, the Scene settings
``scene.kdcast``, ``kdcast_blender.session.state()``, ``kdcast_blender.report`` and the image
datablock "kdcast Preview"; what a preview traces and how settings become kdcast arguments they
ask the add-on's own modules (render_job, build_params), never work out again.
"""

import argparse
import importlib
import math
import os
import sys

import bpy

SCRIPTS = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(SCRIPTS)
if SCRIPTS not in sys.path:
    sys.path.insert(0, SCRIPTS)

import addon_loader  # noqa: E402  (needs the path above)
from png_file import write_png  # noqa: E402


class HeadlessError(Exception):
    """A failure the script reports in one line and exits non-zero for."""


def script_arguments(argv=None):
    """The arguments after Blender's own, i.e. after the first "--"."""
    argv = sys.argv if argv is None else argv
    return argv[argv.index("--") + 1:] if "--" in argv else []


def _imported(loader):
    try:
        return loader(REPO)
    except Exception as exc:
        raise HeadlessError("cannot load the kdcast add-on from {}: {}: {}".format(
            os.path.join(REPO, "addon"), type(exc).__name__, exc)) from exc


def load_addon():
    """Register the add-on from this checkout; returns the kdcast_blender package."""
    return _imported(addon_loader.load_addon)


def addon_module(name):
    """A submodule of the add-on, e.g. addon_module("report") (imported, not registered, when
    load_addon has not run yet)."""
    _imported(addon_loader.import_addon)
    return importlib.import_module("{}.{}".format(addon_loader.PACKAGE, name))


def shading_names():
    """The preview's shading names ('simple', 'shadows', 'brdf', 'cost')."""
    return tuple(addon_module("render_job").SHADING)


def cost_names():
    """What the Cost shading can show per pixel ('nodes', 'leaves', 'tests', 'sah')."""
    return tuple(addon_module("cost_view").COUNTER_TEXTS)


def positive_int(text):
    """argparse type: an integer >= 1."""
    return _int_at_least(text, 1, "a positive integer")


def non_negative_int(text):
    """argparse type: an integer >= 0."""
    return _int_at_least(text, 0, "0 or positive")


def _int_at_least(text, minimum, what):
    value = int(text)
    if value < minimum:
        raise argparse.ArgumentTypeError("must be {}, got {}".format(what, text))
    return value


def add_threads_argument(parser):
    parser.add_argument("--threads", type=positive_int, default=None,
                        help="worker threads (default: all cores)")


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
              threads=None, cost="nodes", cost_top=None):
    """Put the run's choices into the add-on's Scene settings (and the render size, for the
    camera). ``threads``: a count, or None for all cores. ``cost``: the Cost shading's counter;
    ``cost_top``: its colour scale's top (None: automatic, 0 .. the 99th percentile)."""
    if shading not in shading_names():
        raise HeadlessError("unknown shading {!r}: use one of {}".format(
            shading, ", ".join(shading_names())))
    if threads is not None and threads < 1:
        raise HeadlessError("threads must be a positive count (None: all cores), got {}".format(
            threads))
    if width < 1 or height < 1:
        raise HeadlessError("width and height must be positive, got {} x {}".format(width, height))
    if region_size < 0:
        raise HeadlessError("region size must be 0 (full frame) or positive, got {}".format(region_size))
    if cost not in cost_names():
        raise HeadlessError("unknown cost {!r}: use one of {}".format(cost, ", ".join(cost_names())))
    if cost_top is not None and not cost_top > 0:
        raise HeadlessError("the cost range's top must be positive, got {}".format(cost_top))
    settings = scene.kdcast
    settings.shading = shading.upper()
    settings.smooth_normals = smooth
    settings.resolution_x, settings.resolution_y = width, height
    settings.region_size = region_size
    addon_module("build_params").set_threads(settings, threads)
    settings.cost_counter = cost.upper()
    if cost_top is None:
        settings.cost_range_mode = "AUTO"
    else:
        settings.cost_range_top = cost_top
        settings.cost_range_mode = "FIXED"
    settings.view = "CAMERA"
    settings.tone = "CLIP"  # preview.png keeps the renderer's values (the course framework's)
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    return settings


def traced_pixels(settings):
    """Rays one preview casts with these settings (the add-on's RenderJob casts the same)."""
    return addon_module("render_job").frame_of(require_native(), settings).pixels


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
    """How many threads the add-on's kdcast calls run on."""
    build_params = addon_module("build_params")
    return build_params.thread_total(require_native(), build_params.threads(settings))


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
    preview_image = addon_module("preview_image")
    image = bpy.data.images.get(preview_image.PREVIEW_IMAGE_NAME)
    if image is None:
        raise HeadlessError("the preview render left no '{}' image".format(
            preview_image.PREVIEW_IMAGE_NAME))
    return preview_image.read_pixels(image)[..., :3]


def save_preview_png(path):
    return write_png(path, preview_rgb(), bottom_up=True)


def save_cost_outputs(folder):
    """After a Cost render: cost.png (the cost view), cost_legend.png (its colour bar with the
    numbers at both ends) and cost_counts.npz (each pixel's nodes, leaves and tests, uint32,
    row 0 at the bottom, for plotting). Returns {name: path}."""
    import numpy as np
    state = session_state()
    if state.cost is None or state.cost_counts is None:
        raise HeadlessError("the preview render left no cost numbers (was the shading Cost?)")
    cost_view = addon_module("cost_view")
    low, high = state.cost["range"]
    paths = {"cost_image": os.path.join(folder, "cost.png"),
             "cost_legend": os.path.join(folder, "cost_legend.png"),
             "cost_counts": os.path.join(folder, "cost_counts.npz")}
    save_preview_png(paths["cost_image"])
    write_png(paths["cost_legend"], cost_view.legend_rgb(require_native().cost_colour_map(), low, high))
    counts = state.cost_counts
    np.savez_compressed(paths["cost_counts"], nodes=counts.nodes, leaves=counts.leaves, tests=counts.tests,
                        cost_range=np.array(counts.cost_range), region=np.array(counts.region))
    return paths
