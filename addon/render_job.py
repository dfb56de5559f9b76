"""One preview render: everything kdcast.render needs, gathered on the main thread (no bpy).

``RenderJob.render`` touches only numpy arrays and kdcast objects, so a BackgroundJob can run it
on a worker thread. The Shading setting's items and what each asks of kdcast.render are here,
once; Frame says what a preview renders and how many rays it casts (headless scripts ask it too).
A Cost render also keeps its per-pixel counts (``RenderJob.counts``, cost_view.py reads them).
"""

import math
from dataclasses import dataclass

import numpy as np

from . import build_params, camera, cost_view
from .instanced_arrays import InstancedArrays

# The Shading setting: its name (the enum item is the name upper-cased; reports and scripts use
# the name) -> kdcast.render keyword arguments.
SHADING = {
    "simple": dict(shading="simple", shadows=False),
    "shadows": dict(shading="simple", shadows=True),
    "brdf": dict(shading="brdf", shadows=False),
    # Each pixel coloured by its camera ray's work in the tree (shadow rays are not traced).
    "cost": dict(shading="cost", shadows=False),
}


def shading_name(item):
    """'SHADOWS' (the setting's enum item) -> 'shadows'."""
    return item.lower()


@dataclass(frozen=True)
class Frame:
    """The preview image (width x height) and what is rendered of it before the upscale."""
    width: int
    height: int
    render_width: int
    render_height: int
    region: "tuple | None"  # (x0, y0, x1, y1) of the rendered frame, None for all of it

    @property
    def pixels(self):
        """Rays cast: the rendered (before upscaling) frame or region."""
        if self.region is None:
            return self.render_width * self.render_height
        x0, y0, x1, y1 = self.region
        return (x1 - x0) * (y1 - y0)


# kdcast.render hands 16 x 16 pixel tiles to its threads (as headless.RENDER_TILE says): a probe
# of two tiles per thread runs as parallel as the full frame.
PROBE_TILE = 16
# A probe this long is trusted: pauses of the machine are short beside it.
TRUSTED_PROBE_SECONDS = 0.1


@dataclass(frozen=True)
class Prediction:
    """How long a render should take, extrapolated from a probe of its centre."""
    seconds: float        # the whole render
    probe_pixels: int
    probe_seconds: float


# The Size setting: the scene's output size (what the camera frame shows) or the settings' own.
SCENE_SIZE, CUSTOM_SIZE = "SCENE", "CUSTOM"


def output_size(settings, render=None):
    """(width, height) of the preview: the scene's output size (``render`` is scene.render:
    resolution_x/y at resolution_percentage, as Blender's own render sizes it) when the Size
    setting says Scene Output and a scene is given, else the settings' width and height."""
    if render is None or settings.resolution_mode != SCENE_SIZE:
        return settings.resolution_x, settings.resolution_y
    percentage = render.resolution_percentage / 100.0
    return (max(1, int(render.resolution_x * percentage)),
            max(1, int(render.resolution_y * percentage)))


def frame_of(kdcast, settings, render=None):
    """The Frame the settings ask for (size, resolution scale, region size); ``render``
    (scene.render) gives the size when the Size setting follows the scene (output_size)."""
    width, height = output_size(settings, render)
    scale = settings.resolution_scale
    render_width, render_height = kdcast.scaled_size(width, height, scale)
    region = camera.centred_region(render_width, render_height,
                                   int(round(settings.region_size * scale)))
    return Frame(width, height, render_width, render_height, region)


@dataclass
class RenderJob:
    kdcast: object
    scene: object          # kdcast.Scene
    accelerator: object    # kdcast.KdTree or kdcast.BruteForce
    accelerator_name: str  # "KDTREE" or "BRUTE"
    view: camera.View
    frame: Frame
    light: np.ndarray
    shading: str           # the Shading setting's item, e.g. "SHADOWS"
    smooth_normals: bool
    threads: "int | None"
    intersector: str = "WATERTIGHT"
    shadow_offset: str = "SCALED"
    tone: str = "CLIP"     # the Highlights setting (tone_curve): how the image shows it
    cost: str = "NODES"                 # the Cost shading's Counter item
    cost_range: "tuple | None" = None   # None: 0 .. the 99th percentile
    counts: object = None               # kdcast.RenderCounts of the last Cost render
    route: "str | None" = None          # what it traces when not plain: "two-level kd-tree", ...
    tree_stats: "dict | None" = None    # the traced tree's stats when not the session's

    @property
    def pixels(self):
        return self.frame.pixels

    @property
    def is_cost(self):
        return shading_name(self.shading) == "cost"

    def render(self, progress=None):
        """(image at the full width x height, render seconds); a Cost render keeps its counts
        (at the rendered size, before any upscale) in ``self.counts``."""
        frame = self.frame
        extra = dict(return_counts=True) if self.is_cost else {}
        result = self._kdcast_render(frame.region, progress=progress, **extra)
        image, seconds = result[:2]
        self.counts = result[2] if self.is_cost else None
        return self.kdcast.upscale(image, frame.width, frame.height), seconds

    def _cost_arguments(self):
        """kdcast.render's Cost shading arguments ({} for the other shadings)."""
        if not self.is_cost:
            return {}
        return dict(cost=cost_view.counter_name(self.cost), cost_range=self.cost_range)

    def predict(self, thread_count, limit=None):
        """A Prediction of this render's seconds from a probe of a centred square of about two
        tiles per thread (``thread_count``: the threads the render runs); None when the frame
        is hardly larger than the probe (the render is then about as quick as the probe).

        A linear-list ray costs the same wherever it goes, so its prediction is close; a
        kd-tree's centre is usually its busiest part, so its prediction errs long. A probe of a
        millisecond scaled up to the frame turns any pause of the machine (another process, the
        first call's set-up) into minutes: a prediction over ``limit`` seconds is checked with
        probes four times as large, until a probe takes TRUSTED_PROBE_SECONDS or covers a
        quarter of the frame.
        """
        frame = self.frame
        side = PROBE_TILE * math.ceil(math.sqrt(2 * max(1, thread_count)))
        largest = min(frame.render_width, frame.render_height)
        if frame.region is not None:
            x0, y0, x1, y1 = frame.region
            largest = min(x1 - x0, y1 - y0)
        side = min(side, largest)
        prediction = None
        while True:
            probe = camera.centred_region(frame.render_width, frame.render_height, side)
            if probe is None:
                return prediction
            probe_pixels = (probe[2] - probe[0]) * (probe[3] - probe[1])
            if 4 * probe_pixels > frame.pixels:
                return prediction
            seconds = self._render_region(probe)
            prediction = Prediction(seconds * frame.pixels / probe_pixels, probe_pixels, seconds)
            if limit is None or prediction.seconds <= limit or seconds >= TRUSTED_PROBE_SECONDS \
                    or side >= largest:
                return prediction
            side = min(2 * side, largest)

    def _render_region(self, region):
        """Seconds the render of ``region`` of the frame takes (the image is dropped)."""
        return self._kdcast_render(region)[1]

    def _kdcast_render(self, region, **extra):
        """kdcast.render of this job's scene, view and settings over ``region`` of the frame."""
        frame = self.frame
        return self.kdcast.render(
            self.scene, self.accelerator, self.view.view_inverse, self.view.projection_inverse,
            frame.render_width, frame.render_height, self.light,
            smooth_normals=self.smooth_normals, region=region, threads=self.threads,
            intersector=self.intersector.lower(), shadow_offset=self.shadow_offset.lower(),
            **SHADING[shading_name(self.shading)], **self._cost_arguments(), **extra)


# An InstanceTree traces with the watertight test only, and counts no per-ray work.
INSTANCED_INTERSECTOR = "WATERTIGHT"


def needs_flat_scene(settings):
    """Why a preview with these settings cannot trace an InstanceTree (then it traces the
    flattened scene), or None."""
    if settings.accelerator != "KDTREE":
        return "the linear list tests the flattened scene's triangles"
    if shading_name(settings.shading) == "cost":
        return "the cost view counts a single-level tree's work"
    return None


def prepare(kdcast, settings, frame, view, state, accelerator, *, arrays=None, route=None,
            tree_stats=None):
    """The RenderJob of the settings over ``arrays`` (default: the session ``state``'s) and
    ``accelerator``; InstancedArrays with an InstanceTree render as a kdcast.InstanceScene."""
    arrays = state.arrays if arrays is None else arrays
    intersector = settings.intersector
    if isinstance(arrays, InstancedArrays):
        meshes, keywords = arrays.instance_scene_arguments()
        scene = kdcast.InstanceScene(meshes, **keywords)
        intersector = INSTANCED_INTERSECTOR
    else:
        scene = kdcast.Scene(**arrays.scene_kwargs())
    return RenderJob(
        kdcast=kdcast, scene=scene, accelerator=accelerator,
        accelerator_name=settings.accelerator, view=view, frame=frame,
        light=camera.light_position(arrays.lights, view), shading=settings.shading,
        smooth_normals=settings.smooth_normals, threads=build_params.threads(settings),
        intersector=intersector, shadow_offset=settings.shadow_offset,
        tone=getattr(settings, "tone", "CLIP"), cost=getattr(settings, "cost_counter", "NODES"),
        cost_range=cost_view.cost_range(settings), route=route, tree_stats=tree_stats)


def record(state, job, seconds):
    """Store the render's timing in the session (FPS per accelerator); return the FPS."""
    fps = 1.0 / seconds if seconds > 0 else float("inf")
    if job.accelerator_name == "KDTREE":
        state.fps_kdtree, state.render_seconds_kdtree = fps, seconds
    else:
        state.fps_brute, state.render_seconds_brute = fps, seconds
    state.pixels = job.pixels
    state.width, state.height = job.frame.width, job.frame.height
    state.shading, state.smooth_normals = job.shading, job.smooth_normals
    state.threads = job.threads
    state.view_source = job.view.source
    # The last Cost render's numbers (the panel's legend, the report); other shadings clear them.
    state.cost_counts = job.counts
    state.render_route = job.route
    state.cost = (cost_view.summary(job.counts, job.tree_stats or state.stats, job.accelerator_name,
                                    range_given=job.cost_range is not None)
                  if job.counts is not None else None)
    return fps
