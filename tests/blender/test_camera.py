"""Preview views: a 3D view's matrices map like a camera's; orthographic cameras work too."""

import bpy
import numpy as np

import scenes
from conftest import require_feature


class FakeRegionView3D:
    """What viewport_view reads from a RegionView3D."""

    def __init__(self, view_matrix, window_matrix):
        self.view_matrix, self.window_matrix = view_matrix, window_matrix


def ray_through(view, x_ndc, y_ndc):
    point = view.view_inverse @ view.projection_inverse @ np.array([x_ndc, y_ndc, -1.0, 1.0])
    direction = point[:3] / point[3] - view.eye
    return direction / np.linalg.norm(direction)


def test_viewport_with_the_cameras_matrices_equals_the_camera(addon):
    cam = scenes.camera(location=(1.0, -5.0, 3.0), target=(0.0, 0.0, 0.5))
    depsgraph = scenes.update()
    camera_view = addon.camera.camera_view(bpy.context.scene, depsgraph, 80, 60)
    window = cam.calc_matrix_camera(depsgraph, x=80, y=60)
    fake = FakeRegionView3D(cam.matrix_world.inverted(), window)
    for region_size in ((80, 60), (400, 300)):  # same aspect ratio, any pixel size
        view = addon.camera.viewport_view(fake, *region_size, 80, 60)
        np.testing.assert_allclose(view.view_inverse, camera_view.view_inverse, atol=1e-6)
        np.testing.assert_allclose(view.projection_inverse, camera_view.projection_inverse,
                                   atol=1e-6)


def test_viewport_refit_keeps_the_vertical_field_of_view(addon):
    cam = scenes.camera(location=(0.0, -5.0, 0.0), target=(0.0, 0.0, 0.0))
    depsgraph = scenes.update()
    window = cam.calc_matrix_camera(depsgraph, x=200, y=100)  # a 2:1 viewport
    fake = FakeRegionView3D(cam.matrix_world.inverted(), window)
    square = addon.camera.viewport_view(fake, 200, 100, 64, 64)  # rendered square
    wide = addon.camera.viewport_view(fake, 200, 100, 128, 64)
    np.testing.assert_allclose(ray_through(square, 0.0, 1.0), ray_through(wide, 0.0, 1.0),
                               atol=1e-9)
    # The square image sees half the viewport's width: its right edge is the 2:1 view's x=0.5.
    np.testing.assert_allclose(ray_through(square, 1.0, 0.0), ray_through(wide, 0.5, 0.0),
                               atol=1e-9)


def test_orthographic_camera_preview_sees_its_target(addon):
    require_feature(addon, "render")
    scenes.the_scene()
    cam = bpy.context.scene.camera
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 1.0
    cam.location = (-0.8, -7.0, 0.75)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)
    settings = bpy.context.scene.kdcast
    settings.resolution_x = settings.resolution_y = 16
    settings.tone = "CLIP"  # the renderer's values as they are
    scenes.update()
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    image = bpy.data.images["kdcast Preview"]
    pixels = np.empty(16 * 16 * 4, np.float32)
    image.pixels.foreach_get(pixels)
    rgb = pixels.reshape(-1, 4)[:, :3]
    # A 1-unit-wide orthographic view of the 1.5-unit red box: every pixel is red-shaded,
    # (0.5 + |N.L|) Kd with one factor for the three channels (to the image's 8 bits).
    kd = np.array([0.8, 0.1, 0.1])
    factor = rgb[:, :1] / kd[0]
    level = 1.0 / 255.0
    np.testing.assert_allclose(rgb, factor * kd, atol=level)
    assert factor.min() >= 0.5 - level and factor.max() <= 1.5 + level


def test_centred_region(addon):
    assert addon.camera.centred_region(640, 480, 201) == (219, 139, 420, 340)
    assert addon.camera.centred_region(640, 480, 0) is None
    assert addon.camera.centred_region(100, 80, 500) is None
