"""Ray-cast preview: the image holds what kdcast.render returns for the exported arrays, as 8-bit
sRGB values (clamped, nearest of 256 levels), the way the course framework showed it."""

import bpy
import numpy as np
import pytest

import scenes
from conftest import require_feature

WIDTH, HEIGHT = 64, 48
LEVEL = 1.0 / 255.0  # one step of the 8-bit image


def displayed(rgb):
    """The render's values as the 8-bit preview image holds them."""
    return np.rint(np.clip(np.asarray(rgb, np.float32), 0.0, 1.0) * 255.0) / 255.0


@pytest.fixture
def render_scene(addon):
    require_feature(addon, "render")
    objects = scenes.the_scene()
    settings = bpy.context.scene.kdcast
    settings.resolution_x, settings.resolution_y = WIDTH, HEIGHT
    settings.tone = "CLIP"  # the renderer's values as they are (test_soft_highlights: the curve)
    return objects


def camera_matrices(camera, width, height):
    """The contract's mapping, computed here from bpy directly (not through the add-on)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = camera.evaluated_get(depsgraph)
    projection = evaluated.calc_matrix_camera(depsgraph, x=width, y=height)
    return np.array(evaluated.matrix_world), np.array(projection.inverted())


def preview_pixels():
    image = bpy.data.images["kdcast Preview"]
    assert not image.is_float and image.colorspace_settings.name == "sRGB"
    assert tuple(image.size) == (WIDTH, HEIGHT)
    pixels = np.empty(WIDTH * HEIGHT * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(HEIGHT, WIDTH, 4)


def direct_render(addon, kdcast, objects, **kwargs):
    arrays = addon.session.state().arrays
    scene = kdcast.Scene(arrays.vertices, arrays.triangles, triangle_object=arrays.triangle_material,
                         object_diffuse=arrays.material_diffuse,
                         object_specular=arrays.material_specular,
                         object_roughness=arrays.material_roughness,
                         vertex_normals=arrays.vertex_normals)
    tree = kdcast.KdTree(arrays.vertices, arrays.triangles)
    view_inverse, projection_inverse = camera_matrices(objects["camera"], WIDTH, HEIGHT)
    image, _ = kdcast.render(scene, tree, view_inverse, projection_inverse, WIDTH, HEIGHT,
                             np.array(objects["light"].location), **kwargs)
    return image


@pytest.mark.parametrize("shading, smooth, kwargs", [
    ("SIMPLE", False, dict(shading="simple")),
    ("SHADOWS", False, dict(shading="simple", shadows=True)),
    ("BRDF", False, dict(shading="brdf")),
    ("BRDF", True, dict(shading="brdf", smooth_normals=True)),
])
def test_preview_equals_kdcast_render(addon, kdcast, render_scene, shading, smooth, kwargs):
    settings = bpy.context.scene.kdcast
    settings.shading, settings.smooth_normals = shading, smooth
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    pixels = preview_pixels()
    expected = direct_render(addon, kdcast, render_scene, **kwargs)
    np.testing.assert_allclose(pixels[..., :3], displayed(expected), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(pixels[..., 3], 1.0)
    assert np.mean(np.any(np.abs(expected - 0.25) > 1e-3, axis=2)) > 0.3  # the scene is in view
    state = addon.session.state()
    assert state.pixels == WIDTH * HEIGHT and state.fps_kdtree > 0 and state.fps_brute is None
    assert state.shading == shading


def test_camera_looks_at_its_target(addon, kdcast, render_scene):
    """Independent of kdcast.render: the centre pixel shows the red box, simple-shaded."""
    box = render_scene["box"]
    render_scene["camera"].location = (-0.8, -7.0, 0.75)
    render_scene["camera"].rotation_euler = (np.pi / 2, 0.0, 0.0)  # looking along +Y
    scenes.update()
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    centre = preview_pixels()[HEIGHT // 2, WIDTH // 2, :3]
    kd = np.array([0.8, 0.1, 0.1])
    factor = centre[0] / kd[0]
    # (0.5 + |N.L|) Kd: one factor for all three channels, between 0.5 and 1.5 (to 8 bits).
    assert 0.5 - LEVEL <= factor <= 1.5 + LEVEL
    np.testing.assert_allclose(centre, displayed(factor * kd), atol=LEVEL)
    assert box.name in [o.name for o in addon.session.state().arrays.objects]


def test_brute_force_records_its_own_fps_and_matches(addon, render_scene):
    bpy.ops.kdcast.render_preview()
    kd_pixels = preview_pixels().copy()
    bpy.context.scene.kdcast.accelerator = "BRUTE"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    np.testing.assert_allclose(preview_pixels(), kd_pixels, atol=1e-6)
    state = addon.session.state()
    assert state.fps_kdtree > 0 and state.fps_brute > 0
    assert state.render_seconds_brute == pytest.approx(1.0 / state.fps_brute)


def test_region_renders_only_the_centred_square(addon, render_scene):
    bpy.context.scene.kdcast.region_size = 20
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    pixels = preview_pixels()[..., :3]
    x0, y0 = (WIDTH - 20) // 2, (HEIGHT - 20) // 2
    outside = np.ones((HEIGHT, WIDTH), bool)
    outside[y0:y0 + 20, x0:x0 + 20] = False
    np.testing.assert_allclose(pixels[outside], 64 * LEVEL, atol=1e-6)  # the 0.25 background
    assert np.any(np.abs(pixels[~outside] - 0.25) > 1e-3)
    assert addon.session.state().pixels == 400


def test_image_is_reused_and_resized(addon, render_scene):
    bpy.ops.kdcast.render_preview()
    first = bpy.data.images["kdcast Preview"]
    bpy.context.scene.kdcast.resolution_x = 32
    bpy.ops.kdcast.render_preview()
    assert [i.name for i in bpy.data.images] == ["kdcast Preview"]
    assert bpy.data.images["kdcast Preview"] == first
    assert tuple(first.size) == (32, HEIGHT)


def test_no_camera_is_a_clear_error(addon, render_scene):
    bpy.context.scene.camera = None
    with pytest.raises(RuntimeError, match="no active camera"):
        bpy.ops.kdcast.render_preview()
    assert "kdcast Preview" not in bpy.data.images


def test_empty_scene_is_a_clear_error(addon):
    require_feature(addon, "render")
    scenes.camera()
    with pytest.raises(RuntimeError, match="no visible mesh triangles"):
        bpy.ops.kdcast.render_preview()


def test_missing_renderer_fails_clearly(addon, render_scene, monkeypatch):
    class TreeOnly:  # a native build without the renderer
        KdTree = BruteForce = object
    monkeypatch.setattr(addon.native, "_module", TreeOnly)
    with pytest.raises(RuntimeError, match="no Scene, render, Cancelled"):
        bpy.ops.kdcast.render_preview()


def test_invoke_renders_synchronously_headless(addon, render_scene):
    """INVOKE_DEFAULT (what a button does) must not start a modal render in `blender -b`."""
    assert bpy.ops.kdcast.render_preview("INVOKE_DEFAULT") == {"FINISHED"}
    assert addon.session.state().fps_kdtree > 0
    assert addon.session.state().render_progress is None


def test_background_render_matches_and_cancels(addon, render_scene):
    """The UI's worker-thread render (modal operator) gives the same image and honours Esc."""
    from kdcast_blender.background import BackgroundJob
    from kdcast_blender.preview import prepare_job

    def background_render(job):
        return BackgroundJob(job.render, cancelled_type=job.kdcast.Cancelled)

    job = prepare_job(bpy.context, allow_viewport=False)
    expected, _ = job.render()
    render = background_render(job)
    render.start()
    render._thread.join(timeout=60)
    assert render.error is None and not render.running
    np.testing.assert_array_equal(render.result[0], expected)
    assert render.fraction == 1.0
    # A frame long enough to be polled (brute force, one thread), cancelled before it starts.
    settings = bpy.context.scene.kdcast
    settings.accelerator, settings.threads = "BRUTE", 1
    settings.resolution_x, settings.resolution_y = 400, 300
    slow = background_render(prepare_job(bpy.context, allow_viewport=False))
    slow.cancelled = True
    slow.start()
    slow._thread.join(timeout=60)
    assert slow.was_cancelled() and slow.result is None


def test_preview_is_shown_in_an_open_image_editor(addon, render_scene):
    windows = bpy.context.window_manager.windows
    if not len(windows) or windows[0].screen is None:
        pytest.fail("this Blender build has no window to hold an Image Editor")
    area = windows[0].screen.areas[0]
    old_type = area.type
    area.type = "IMAGE_EDITOR"
    try:
        assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
        assert area.spaces.active.image == bpy.data.images["kdcast Preview"]
    finally:
        area.type = old_type


def test_preview_shows_grey_64_through_blenders_display_transform(addon, render_scene, tmp_path):
    """Saved "as render" with the Standard view, an image goes through the same display
    transform the Image Editor applies: the renderer's 0.25 background must come out as 64,
    as in the course framework, not as 137 (0.25 through the sRGB curve, a float image's fate)."""
    bpy.context.scene.kdcast.region_size = 8  # the rest of the frame stays background
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure, scene.view_settings.gamma = 0.0, 1.0
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    path = str(tmp_path / "displayed.png")
    bpy.data.images["kdcast Preview"].save_render(path, scene=scene)
    shown = bpy.data.images.load(path)
    try:
        corner = np.empty(shown.size[0] * shown.size[1] * 4, np.float32)
        shown.pixels.foreach_get(corner)
        corner = corner.reshape(HEIGHT, WIDTH, 4)[:4, :4, :3]
        np.testing.assert_array_equal(np.rint(corner * 255.0), 64.0)
    finally:
        bpy.data.images.remove(shown)


def test_the_preview_follows_the_scene_output_size_by_default(addon):
    require_feature(addon, "render")
    scenes.the_scene()
    render, settings = bpy.context.scene.render, bpy.context.scene.kdcast
    render.resolution_x, render.resolution_y, render.resolution_percentage = 160, 90, 50
    assert settings.resolution_mode == "SCENE"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    assert tuple(bpy.data.images["kdcast Preview"].size) == (80, 45)
    settings.resolution_x = 32  # a width typed in is a custom size
    assert settings.resolution_mode == "CUSTOM"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    assert tuple(bpy.data.images["kdcast Preview"].size) == (32, settings.resolution_y)


def test_soft_highlights_keep_the_dark_values_and_never_clip_a_lit_face(addon, kdcast,
                                                                        render_scene):
    settings = bpy.context.scene.kdcast
    settings.tone = "SOFT"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    shown = preview_pixels()[..., :3]
    rendered = direct_render(addon, kdcast, render_scene, shading="simple")
    knee, level = addon.tone_curve.KNEE, 1.0 / 255.0
    dark = rendered <= knee
    np.testing.assert_allclose(shown[dark], displayed(rendered)[dark], atol=1e-6)
    bright = (rendered > knee) & (rendered < 2.5)
    assert bright.any(), "nothing in the scene is brighter than the knee"
    assert (shown[bright] < 1.0).all() and (shown[bright] >= knee - level).all()
    order = np.argsort(rendered[bright])  # brighter stays brighter
    assert (np.diff(shown[bright][order]) >= -level).all()
