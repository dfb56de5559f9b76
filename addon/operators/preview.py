"""Ray-cast preview: kdcast.render into the image "kdcast Preview".

Headless (EXEC_DEFAULT, ``blender -b``) it renders synchronously. Invoked from the UI it renders
on a worker thread (kdcast releases the GIL) while a modal handler shows the progress and lets
Esc cancel; the worker touches no bpy data, only the exported numpy arrays.
"""

import threading
from dataclasses import dataclass

import bpy
import numpy as np

from .. import camera, native, session
from ..preview_image import show_in_image_editors, write_preview
from ..props import thread_count
from .common import OperatorError, brute_force, redraw_areas, reported, scene_state, settings_of

# Add-on shading setting -> kdcast.render keyword arguments.
SHADING_ARGUMENTS = {
    "SIMPLE": dict(shading="simple", shadows=False),
    "SHADOWS": dict(shading="simple", shadows=True),
    "BRDF": dict(shading="brdf", shadows=False),
}


@dataclass
class RenderJob:
    """Everything one kdcast.render call needs, gathered on the main thread."""
    kdcast: object
    scene: object          # kdcast.Scene
    accelerator: object    # kdcast.KdTree or kdcast.BruteForce
    accelerator_name: str  # "KDTREE" or "BRUTE"
    view: camera.View
    width: int
    height: int
    light: np.ndarray
    shading: str
    smooth_normals: bool
    region: "tuple | None"
    threads: "int | None"
    intersector: str = "WATERTIGHT"
    shadow_offset: str = "SCALED"
    # The frame is rendered at (render_width, render_height) and upscaled to (width, height).
    render_width: int = 0
    render_height: int = 0

    @property
    def pixels(self):
        """Rays cast: the rendered (before upscaling) frame or region."""
        if self.region is None:
            return self.render_width * self.render_height
        x0, y0, x1, y1 = self.region
        return (x1 - x0) * (y1 - y0)

    def render(self, progress=None):
        image, seconds = self.kdcast.render(
            self.scene, self.accelerator, self.view.view_inverse, self.view.projection_inverse,
            self.render_width, self.render_height, self.light, smooth_normals=self.smooth_normals,
            region=self.region, threads=self.threads, progress=progress,
            intersector=self.intersector.lower(), shadow_offset=self.shadow_offset.lower(),
            **SHADING_ARGUMENTS[self.shading])
        return self.kdcast.upscale(image, self.width, self.height), seconds


def _viewport(context):
    """(RegionView3D, WINDOW region) of the 3D view the operator runs in, else of any open one."""
    areas = []
    if context.area is not None and context.area.type == "VIEW_3D":
        areas.append(context.area)
    screen = getattr(context, "screen", None)
    if screen is not None:
        areas += [a for a in screen.areas if a.type == "VIEW_3D"]
    for area in areas:
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        if region is not None and area.spaces.active.region_3d is not None:
            return area.spaces.active.region_3d, region
    return None, None


def choose_view(context, settings, width, height, allow_viewport):
    """The camera or 3D view the preview renders, per the View setting."""
    region_3d, region = _viewport(context) if allow_viewport else (None, None)
    mode = settings.view
    if mode == "VIEWPORT" and region_3d is None:
        raise OperatorError("No 3D Viewport to render from: open one, or set View to Active Camera")
    use_viewport = region_3d is not None and (
        mode == "VIEWPORT" or (mode == "AUTO" and region_3d.view_perspective != "CAMERA"))
    if use_viewport:
        return camera.viewport_view(region_3d, region.width, region.height, width, height)
    depsgraph = context.evaluated_depsgraph_get()
    return camera.camera_view(context.scene, depsgraph, width, height)


def prepare_job(context, allow_viewport):
    kdcast = native.require("render")
    settings = settings_of(context)
    width, height = settings.resolution_x, settings.resolution_y
    scale = settings.resolution_scale
    render_width, render_height = kdcast.scaled_size(width, height, scale)
    try:
        view = choose_view(context, settings, render_width, render_height, allow_viewport)
    except camera.ViewError as exc:
        raise OperatorError(str(exc)) from exc
    state = scene_state(context, smooth_normals=settings.smooth_normals)
    arrays = state.arrays
    accelerator = state.tree if settings.accelerator == "KDTREE" else brute_force(kdcast, state)
    return RenderJob(
        kdcast=kdcast, scene=kdcast.Scene(**arrays.scene_kwargs()), accelerator=accelerator,
        accelerator_name=settings.accelerator, view=view, width=width, height=height,
        light=camera.light_position(arrays.lights, view), shading=settings.shading,
        smooth_normals=settings.smooth_normals,
        region=camera.centred_region(render_width, render_height,
                                     int(round(settings.region_size * scale))),
        threads=thread_count(settings), intersector=settings.intersector,
        shadow_offset=settings.shadow_offset, render_width=render_width,
        render_height=render_height)


class BackgroundRender:
    """One RenderJob on a worker thread. The thread touches only this object and numpy/kdcast
    (never bpy, never the operator), so Blender's UI keeps running while it renders."""

    def __init__(self, job):
        self.job = job
        self.fraction = 0.0
        self.cancelled = False
        self.result = None
        self.error = None
        self._thread = threading.Thread(target=self._work, name="kdcast preview", daemon=True)

    def start(self):
        self._thread.start()

    def _work(self):
        try:
            self.result = self.job.render(progress=self._progress)
        except BaseException as exc:  # handed to the main thread, which reports it
            self.error = exc

    def _progress(self, fraction):
        self.fraction = fraction
        return not self.cancelled

    @property
    def running(self):
        return self._thread.is_alive()

    def cancel(self):
        """Ask kdcast to stop (at its next progress call) and wait for the thread."""
        self.cancelled = True
        self._thread.join()

    def was_cancelled(self):
        cancelled = getattr(self.job.kdcast, "Cancelled", None)
        return cancelled is not None and isinstance(self.error, cancelled)


def record(job, seconds):
    """Store the render's timing in the session (FPS per accelerator)."""
    state = session.state()
    fps = 1.0 / seconds if seconds > 0 else float("inf")
    if job.accelerator_name == "KDTREE":
        state.fps_kdtree, state.render_seconds_kdtree = fps, seconds
    else:
        state.fps_brute, state.render_seconds_brute = fps, seconds
    state.pixels = job.pixels
    state.width, state.height = job.width, job.height
    state.shading, state.smooth_normals = job.shading, job.smooth_normals
    state.threads = job.threads
    state.view_source = job.view.source
    return fps


class KDCAST_OT_render_preview(bpy.types.Operator):
    """Ray-cast the scene through the kd-tree (or the linear list) into "kdcast Preview\""""
    bl_idname = "kdcast.render_preview"
    bl_label = "Ray-cast Preview"
    bl_options = {"REGISTER"}

    def execute(self, context):
        return reported(self, self._render_now, context)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        if session.state().render_progress is not None:
            self.report({"WARNING"}, "A kdcast preview is already rendering (Esc cancels it)")
            return {"CANCELLED"}
        return reported(self, self._start, context)

    # -- synchronous (scripts, blender -b) --------------------------------------------------
    def _render_now(self, context):
        job = prepare_job(context, allow_viewport=not bpy.app.background)
        image, seconds = job.render()
        self._finish_render(context, job, image, seconds)
        return {"FINISHED"}

    def _finish_render(self, context, job, image, seconds):
        preview = write_preview(image)
        show_in_image_editors(context.window_manager, preview)
        fps = record(job, seconds)
        self.report({"INFO"}, "kdcast preview: {} pixels in {:.4f} s ({:.1f} FPS, {}) from {}"
                    .format(job.pixels, seconds, fps,
                            "kd-tree" if job.accelerator_name == "KDTREE" else "linear list",
                            job.view.source))

    # -- modal (UI): worker thread + progress + Esc ----------------------------------------
    def _start(self, context):
        self._render = BackgroundRender(prepare_job(context, allow_viewport=True))
        window_manager = context.window_manager
        self._timer = window_manager.event_timer_add(0.1, window=context.window)
        window_manager.modal_handler_add(self)
        window_manager.progress_begin(0, 100)
        context.workspace.status_text_set("kdcast preview: rendering, Esc to cancel")
        session.state().render_progress = 0.0
        self._render.start()
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        render = self._render
        if event.type == "ESC" and event.value == "PRESS":
            render.cancel()
            self._stop(context)
            self.report({"WARNING"}, "kdcast preview cancelled")
            return {"CANCELLED"}
        if event.type == "TIMER":
            if render.running:
                session.state().render_progress = render.fraction
                context.window_manager.progress_update(int(100 * render.fraction))
                redraw_areas(context, "VIEW_3D")
                return {"RUNNING_MODAL"}
            self._stop(context)
            return reported(self, self._collect, context)
        return {"PASS_THROUGH"}

    def _collect(self, context):
        render = self._render
        if render.was_cancelled():
            self.report({"WARNING"}, "kdcast preview cancelled")
            return {"CANCELLED"}
        if render.error is not None:
            raise render.error
        image, seconds = render.result
        self._finish_render(context, render.job, image, seconds)
        return {"FINISHED"}

    def _stop(self, context):
        window_manager = context.window_manager
        window_manager.event_timer_remove(self._timer)
        window_manager.progress_end()
        context.workspace.status_text_set(None)
        session.state().render_progress = None
        redraw_areas(context, "VIEW_3D")


CLASSES = (KDCAST_OT_render_preview,)
