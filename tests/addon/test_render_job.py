"""render_job: what a preview renders (Frame), the Shading table, and RenderJob on a worker thread."""

import os
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings as hypothesis_settings, strategies as st

from kdcast_addon import render_job
from kdcast_addon.background import BackgroundJob
from kdcast_addon.camera import View
from kdcast_addon.scene_arrays import SceneArrays

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "native"))
from test_render import camera  # noqa: E402  (the native tests' pinhole camera)

BACKGROUND = 0.25  # kdcast.render's colour for misses and pixels outside the region


def wall(size=1e4):
    """Two triangles filling any view from the origin looking along -y."""
    vertices = np.array([[-size, -5, -size], [size, -5, -size], [size, -5, size], [-size, -5, size]],
                        np.float32)
    return vertices, np.array([[0, 1, 2], [0, 2, 3]], np.int32)


def preview_settings(**changes):
    values = dict(resolution_x=40, resolution_y=30, resolution_scale=1.0, region_size=0,
                  accelerator="KDTREE", shading="SIMPLE", smooth_normals=False, threads_mode="AUTO",
                  threads=1, intersector="WATERTIGHT", shadow_offset="SCALED",
                  resolution_mode="CUSTOM", tone="CLIP")
    values.update(changes)
    return SimpleNamespace(**values)


def job_for(kdcast, s):
    vertices, triangles = wall()
    arrays = SceneArrays(vertices, triangles, np.zeros(2, np.int32), np.zeros(2, np.int32),
                         np.zeros(2, np.int32), np.full((1, 3), 0.8, np.float32),
                         np.full((1, 3), 0.04, np.float32), np.full(1, 32.0, np.float32), None,
                         lights=np.array([[0.0, 0.0, 3.0]], np.float32))
    frame = render_job.frame_of(kdcast, s)
    view_inverse, projection_inverse = camera((0.0, 0.0, 0.0), (0.0, -5.0, 0.0),
                                              frame.render_width, frame.render_height)
    view = View(view_inverse, projection_inverse, "test camera")
    state = SimpleNamespace(arrays=arrays)
    return render_job.prepare(kdcast, s, frame, view, state, kdcast.KdTree(vertices, triangles))


@hypothesis_settings(max_examples=25, deadline=None)
@given(st.integers(1, 48), st.integers(1, 48), st.sampled_from([1.0, 0.5, 0.3, 0.05]),
       st.integers(0, 60))
def test_frame_pixels_are_the_rays_the_renderer_casts(kdcast, width, height, scale, region_size):
    s = preview_settings(resolution_x=width, resolution_y=height, resolution_scale=scale,
                         region_size=region_size)
    job = job_for(kdcast, s)
    frame = job.frame
    image, _ = kdcast.render(job.scene, job.accelerator, job.view.view_inverse,
                             job.view.projection_inverse, frame.render_width, frame.render_height,
                             job.light, region=frame.region)
    traced = int(np.any(np.abs(image - BACKGROUND) > 1e-6, axis=2).sum())
    assert traced == frame.pixels == job.pixels
    assert (frame.width, frame.height) == (width, height)


def test_the_course_region():
    frame = render_job.frame_of(__import__("kdcast"), preview_settings(resolution_x=640,
                                                                       resolution_y=480,
                                                                       region_size=201))
    assert frame.region == (219, 139, 420, 340) and frame.pixels == 201 * 201


def test_shading_table_asks_kdcast_for_what_it_knows(kdcast):
    shadings = {args["shading"] for args in render_job.SHADING.values()}
    assert shadings == set(kdcast.DEFAULTS["shading"].choices)
    assert {args["shadows"] for args in render_job.SHADING.values()} == {False, True}
    for name in render_job.SHADING:
        assert render_job.shading_name(name.upper()) == name


@pytest.mark.parametrize("shading", ["SIMPLE", "SHADOWS", "BRDF"])
def test_job_renders_what_kdcast_render_renders(kdcast, shading):
    job = job_for(kdcast, preview_settings(shading=shading, resolution_scale=0.5))
    image, seconds = job.render()
    frame = job.frame
    direct, _ = kdcast.render(job.scene, job.accelerator, job.view.view_inverse,
                              job.view.projection_inverse, frame.render_width, frame.render_height,
                              job.light, **render_job.SHADING[shading.lower()])
    np.testing.assert_array_equal(image, kdcast.upscale(direct, 40, 30))
    assert image.shape == (30, 40, 3) and seconds >= 0


def test_record_keeps_the_timing_per_accelerator(kdcast):
    job = job_for(kdcast, preview_settings(threads_mode="FIXED", threads=2))
    state = SimpleNamespace()
    assert render_job.record(state, job, 0.5) == 2.0
    assert state.fps_kdtree == 2.0 and state.render_seconds_kdtree == 0.5
    assert state.pixels == 40 * 30 and state.threads == 2 and state.view_source == "test camera"


def test_a_job_on_a_worker_thread_matches_and_cancels(kdcast):
    job = job_for(kdcast, preview_settings())
    expected, _ = job.render()
    worker = BackgroundJob(job.render, cancelled_type=kdcast.Cancelled)
    worker.start()
    assert worker.wait(timeout=60) and worker.error is None
    np.testing.assert_array_equal(worker.result[0], expected)
    assert worker.fraction == 1.0 and not worker.was_cancelled()
    # A frame long enough to be polled (the linear list over many triangles, one thread),
    # cancelled before it starts, as if Esc came before the first progress call.
    rng = np.random.default_rng(2)
    vertices = rng.uniform(-1, 1, (60000, 3)).astype(np.float32)
    triangles = np.arange(60000, dtype=np.int32).reshape(-1, 3)
    slow = render_job.RenderJob(
        kdcast, kdcast.Scene(vertices, triangles), kdcast.BruteForce(vertices, triangles), "BRUTE",
        job.view, render_job.Frame(200, 150, 200, 150, None), job.light, "SIMPLE", False, 1)
    stopped = BackgroundJob(slow.render, cancelled_type=kdcast.Cancelled)
    stopped.cancelled = True
    stopped.start()
    assert stopped.wait(timeout=60)
    assert stopped.was_cancelled() and stopped.result is None


def scene_output(x, y, percentage):
    return SimpleNamespace(resolution_x=x, resolution_y=y, resolution_percentage=percentage)


@pytest.mark.parametrize("x, y, percentage, size", [
    (1920, 1080, 100, (1920, 1080)), (1920, 1080, 25, (480, 270)), (1920, 1080, 50, (960, 540)),
    (1001, 999, 33, (330, 329)), (4, 4, 1, (1, 1))])
def test_the_scene_output_size_is_blenders_render_size(kdcast, x, y, percentage, size):
    s = preview_settings(resolution_mode=render_job.SCENE_SIZE)
    assert render_job.output_size(s, scene_output(x, y, percentage)) == size
    frame = render_job.frame_of(kdcast, s, scene_output(x, y, percentage))
    assert (frame.width, frame.height) == size


def test_a_custom_size_ignores_the_scene(kdcast):
    s = preview_settings(resolution_mode=render_job.CUSTOM_SIZE)
    assert render_job.output_size(s, scene_output(1920, 1080, 100)) == (40, 30)
    assert render_job.output_size(preview_settings(resolution_mode="SCENE")) == (40, 30)


def test_prediction_scales_the_probe_to_the_frame(kdcast):
    job = job_for(kdcast, preview_settings(resolution_x=640, resolution_y=480))
    prediction = job.predict(thread_count=2)
    assert prediction.probe_pixels == 32 * 32  # two 16 x 16 tiles per thread, rounded to a square
    assert prediction.seconds == pytest.approx(prediction.probe_seconds * 640 * 480 / 1024)
    assert prediction.seconds >= 0


def test_no_prediction_for_a_frame_hardly_larger_than_the_probe(kdcast):
    assert job_for(kdcast, preview_settings(resolution_x=40, resolution_y=30)).predict(2) is None
    small_region = job_for(kdcast, preview_settings(resolution_x=640, resolution_y=480,
                                                    region_size=20))
    assert small_region.predict(2) is None


def test_the_linear_list_prediction_is_close(kdcast):
    """Every linear-list ray costs the same: the probe's extrapolation lands near the real time
    (within a factor of 3 either way, on a loaded machine)."""
    rng = np.random.default_rng(5)
    vertices = rng.uniform(-1, 1, (6000, 3)).astype(np.float32)
    vertices[:, 1] -= 5.0
    triangles = np.arange(6000, dtype=np.int32).reshape(-1, 3)
    base = job_for(kdcast, preview_settings())
    job = render_job.RenderJob(
        kdcast, kdcast.Scene(vertices, triangles), kdcast.BruteForce(vertices, triangles),
        "BRUTE", base.view, render_job.Frame(256, 192, 256, 192, None), base.light, "SIMPLE",
        False, 1)
    prediction = job.predict(thread_count=1)
    _, seconds = job.render()
    assert seconds / 3 < prediction.seconds < 3 * seconds


def probing(job, seconds_of):
    """Replace the job's probe renders with ``seconds_of(pixels)``; the probes' sizes, in order."""
    sizes = []

    def fake(region):
        x0, y0, x1, y1 = region
        sizes.append((x1 - x0) * (y1 - y0))
        return seconds_of(sizes[-1], len(sizes))
    job._render_region = fake
    return sizes


def test_a_prediction_over_the_limit_is_checked_with_larger_probes(kdcast):
    """A pause of the machine during the first, millisecond probe predicts minutes; the larger
    probes that follow see the render's real pace."""
    job = job_for(kdcast, preview_settings(resolution_x=640, resolution_y=480))
    pace = 1e-7  # seconds per pixel: the frame takes 0.03 s
    sizes = probing(job, lambda pixels, call: pixels * pace + (0.05 if call == 1 else 0.0))
    prediction = job.predict(thread_count=2, limit=10.0)
    assert sizes[0] == 32 * 32 and len(sizes) == 2 and sizes[1] == 64 * 64
    assert prediction.probe_pixels == 64 * 64
    assert prediction.seconds == pytest.approx(640 * 480 * pace)


def test_a_slow_render_stays_predicted_slow(kdcast):
    job = job_for(kdcast, preview_settings(resolution_x=640, resolution_y=480))
    pace = 1e-4  # the frame takes 31 s
    sizes = probing(job, lambda pixels, call: pixels * pace)
    prediction = job.predict(thread_count=2, limit=10.0)
    # 1,024 pixels take 0.1 s: trusted at once.
    assert sizes == [32 * 32] and prediction.seconds == pytest.approx(640 * 480 * pace)
    slower_start = probing(job, lambda pixels, call: pixels * pace / 4)
    prediction = job.predict(thread_count=2, limit=1.0)
    assert slower_start == [32 * 32, 64 * 64] and prediction.seconds > 1.0


def test_probes_stop_at_a_quarter_of_the_frame(kdcast):
    job = job_for(kdcast, preview_settings(resolution_x=640, resolution_y=480))
    sizes = probing(job, lambda pixels, call: 0.05 if call == 1 else 1e-9)
    job.predict(thread_count=2, limit=1e-12)  # never satisfied: the probes grow to their end
    # 256 x 256 is a fifth of 640 x 480; 480 x 480 (the next, cut to the frame) would be 3/4.
    assert sizes == [32 * 32, 64 * 64, 128 * 128, 256 * 256]
    assert job_for(kdcast, preview_settings(resolution_x=640, resolution_y=480)).predict(
        2, limit=None).probe_pixels == 32 * 32
