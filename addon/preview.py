"""Ray-cast preview: a RenderJob of the scene's settings, and its image shown in "kdcast Preview".
Used by operators/preview.py (which runs the job now, or on a worker thread with progress)."""

from . import (build_params, camera, memory_guard, native, render_job, readable, scene_tree,
               session, tone_curve)
from .errors import UserError
from .preview_image import show_in_image_editors, write_preview
from .instanced_arrays import InstancedArrays
from .tree_build import brute_force, flat_tree, flattened


def prepare_job(context, allow_viewport):
    """Everything the preview's kdcast.render needs, gathered here on the main thread."""
    kdcast = native.require("render")
    settings = context.scene.kdcast
    frame = render_job.frame_of(kdcast, settings, context.scene.render)
    view = camera.choose_view(context, settings.view, frame.render_width, frame.render_height,
                              allow_viewport)
    state = scene_tree.current(context, smooth_normals=settings.smooth_normals)
    if not isinstance(state.arrays, InstancedArrays):
        accelerator = state.tree if settings.accelerator == "KDTREE" else brute_force(kdcast, state)
        return render_job.prepare(kdcast, settings, frame, view, state, accelerator)
    why_flat = render_job.needs_flat_scene(settings)
    if why_flat is None:
        return render_job.prepare(kdcast, settings, frame, view, state, state.tree,
                                  route="two-level kd-tree")
    # The instanced scene flattened (once per tree): what these settings need.
    refusal = flat_memory_refusal(kdcast, state, settings)
    if refusal is not None:
        raise UserError(refusal)
    if settings.accelerator == "KDTREE":
        tree = flat_tree(kdcast, state)
        return render_job.prepare(kdcast, settings, frame, view, state, tree,
                                  arrays=flattened(state), tree_stats=dict(tree.stats),
                                  route="flattened kd-tree: " + why_flat)
    return render_job.prepare(kdcast, settings, frame, view, state, brute_force(kdcast, state),
                              arrays=flattened(state), route="flattened: " + why_flat)


def finish(context, job, image, seconds):
    """Show the rendered image and record its timing; the Info line to report."""
    # A Cost render's colours are a legend's: never toned.
    preview = write_preview(tone_curve.apply(image, tone_curve.CLIP if job.is_cost else job.tone))
    show_in_image_editors(context.window_manager, preview)
    fps = render_job.record(session.state(), job, seconds)
    return "kdcast preview: {} pixels in {} ({}, {}) from {}".format(
        readable.count(job.pixels), readable.duration(seconds), readable.rate(fps),
        "kd-tree" if job.accelerator_name == "KDTREE" else "every triangle", job.view.source)


def flat_memory_refusal(kdcast, state, settings):
    """Why the session's instanced scene cannot be flattened for these settings' preview (it
    would not fit in memory: the guard's numbers), or None (it fits, is flattened already, or
    the preview traces the two-level tree)."""
    arrays = state.arrays
    why = render_job.needs_flat_scene(settings)
    if not isinstance(arrays, InstancedArrays) or why is None or state.flat_arrays is not None:
        return None
    vertices = int(sum(len(arrays.meshes[m].positions) for m in arrays.instance_mesh))
    try:
        memory_guard.check(kdcast, arrays.triangle_count, vertices,
                           smooth_normals=settings.smooth_normals,
                           threads=build_params.threads(settings))
    except memory_guard.MemoryGuardError as exc:
        return ("This preview needs the scene flattened ({}), and {}. Or choose the kd-tree "
                "and another shading: the two-level tree renders the scene as it is".format(why, exc))
    return None
