"""Ray-cast preview: a RenderJob of the scene's settings, and its image shown in "kdcast Preview".
Used by operators/preview.py (which runs the job now, or on a worker thread with progress)."""

from . import camera, native, render_job, readable, scene_tree, session, tone_curve
from .preview_image import show_in_image_editors, write_preview
from .tree_build import brute_force


def prepare_job(context, allow_viewport):
    """Everything the preview's kdcast.render needs, gathered here on the main thread."""
    kdcast = native.require("render")
    settings = context.scene.kdcast
    frame = render_job.frame_of(kdcast, settings, context.scene.render)
    view = camera.choose_view(context, settings.view, frame.render_width, frame.render_height,
                              allow_viewport)
    state = scene_tree.current(context, smooth_normals=settings.smooth_normals)
    accelerator = state.tree if settings.accelerator == "KDTREE" else brute_force(kdcast, state)
    return render_job.prepare(kdcast, settings, frame, view, state, accelerator)


def finish(context, job, image, seconds):
    """Show the rendered image and record its timing; the Info line to report."""
    # A Cost render's colours are a legend's: never toned.
    preview = write_preview(tone_curve.apply(image, tone_curve.CLIP if job.is_cost else job.tone))
    show_in_image_editors(context.window_manager, preview)
    fps = render_job.record(session.state(), job, seconds)
    return "kdcast preview: {} pixels in {} ({}, {}) from {}".format(
        readable.count(job.pixels), readable.duration(seconds), readable.rate(fps),
        "kd-tree" if job.accelerator_name == "KDTREE" else "every triangle", job.view.source)
