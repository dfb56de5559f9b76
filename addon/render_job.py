"""One preview render: everything kdcast.render needs, gathered on the main thread (no bpy).

``RenderJob.render`` touches only numpy arrays and kdcast objects, so a BackgroundJob can run it
on a worker thread. The Shading setting's items and what each asks of kdcast.render are here,
once; Frame says what a preview renders and how many rays it casts (headless scripts ask it too).
A Cost render also keeps its per-pixel counts (``RenderJob.counts``, cost_view.py reads them).
"""

from dataclasses import dataclass

import numpy as np

from . import build_params, camera, cost_view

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


def frame_of(kdcast, settings):
    """The Frame the settings ask for (resolution, resolution scale, region size)."""
    width, height, scale = settings.resolution_x, settings.resolution_y, settings.resolution_scale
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
    cost: str = "NODES"                 # the Cost shading's Counter item
    cost_range: "tuple | None" = None   # None: 0 .. the 99th percentile
    counts: object = None               # kdcast.RenderCounts of the last Cost render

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
        extra = {}
        if self.is_cost:
            extra = dict(cost=cost_view.counter_name(self.cost), cost_range=self.cost_range,
                         return_counts=True)
        result = self.kdcast.render(
            self.scene, self.accelerator, self.view.view_inverse, self.view.projection_inverse,
            frame.render_width, frame.render_height, self.light,
            smooth_normals=self.smooth_normals, region=frame.region, threads=self.threads,
            progress=progress, intersector=self.intersector.lower(),
            shadow_offset=self.shadow_offset.lower(), **SHADING[shading_name(self.shading)], **extra)
        image, seconds = result[:2]
        self.counts = result[2] if self.is_cost else None
        return self.kdcast.upscale(image, frame.width, frame.height), seconds


def prepare(kdcast, settings, frame, view, state, accelerator):
    """The RenderJob of the settings over the session ``state``'s arrays and ``accelerator``."""
    arrays = state.arrays
    return RenderJob(
        kdcast=kdcast, scene=kdcast.Scene(**arrays.scene_kwargs()), accelerator=accelerator,
        accelerator_name=settings.accelerator, view=view, frame=frame,
        light=camera.light_position(arrays.lights, view), shading=settings.shading,
        smooth_normals=settings.smooth_normals, threads=build_params.threads(settings),
        intersector=settings.intersector, shadow_offset=settings.shadow_offset,
        cost=getattr(settings, "cost_counter", "NODES"), cost_range=cost_view.cost_range(settings))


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
    state.cost = (cost_view.summary(job.counts, state.stats, job.accelerator_name,
                                    range_given=job.cost_range is not None)
                  if job.counts is not None else None)
    return fps
