"""The preview's view: inverse view and projection matrices from a camera or a 3D view.

kdcast.render takes the course framework's camera: ``view_inverse`` (camera to world) and
``projection_inverse`` (clip space to camera space), both 4x4 numpy float64. choose_view picks
the camera or the 3D view the View setting asks for (it reads bpy objects, imports no bpy).
"""

from dataclasses import dataclass

import numpy as np


class ViewError(ValueError):
    """No usable view (no camera, degenerate camera)."""


@dataclass
class View:
    view_inverse: np.ndarray        # (4, 4)
    projection_inverse: np.ndarray  # (4, 4)
    source: str                     # "camera 'Camera'" or "3D view"

    @property
    def eye(self):
        return self.view_inverse[:3, 3].copy()


def _inverse(matrix, what):
    m = np.array(matrix, dtype=np.float64)
    if not np.isfinite(m).all() or abs(np.linalg.det(m)) < 1e-300:
        raise ViewError("The {} matrix is singular (zero scale or zero size?)".format(what))
    return np.linalg.inv(m)


def camera_view(scene, depsgraph, width, height):
    """View of the scene's active camera for a width x height image."""
    camera = scene.camera
    if camera is None:
        raise ViewError("The scene has no active camera: add one (Add > Camera) and make it "
                        "active, or run the preview from a 3D Viewport to use its view")
    if camera.type != "CAMERA":
        raise ViewError("The active camera '{}' is not a camera object".format(camera.name))
    evaluated = camera.evaluated_get(depsgraph)
    render = scene.render
    projection = evaluated.calc_matrix_camera(depsgraph, x=width, y=height,
                                              scale_x=render.pixel_aspect_x,
                                              scale_y=render.pixel_aspect_y)
    # Object scale on a camera does not change what it sees: keep only rotation and position.
    view_inverse = np.array(evaluated.matrix_world.normalized(), dtype=np.float64)
    if not np.isfinite(view_inverse).all():
        raise ViewError("The camera '{}' has a non-finite transform".format(camera.name))
    return View(view_inverse, _inverse(projection, "camera projection"),
                "camera '{}'".format(camera.name))


def viewport_view(region_3d, region_width, region_height, width, height):
    """View of a 3D Viewport region, its window matrix refitted to a width x height image.

    The viewport's projection fits the region's aspect ratio; the preview keeps the vertical
    field of view and widens or narrows the horizontal one to the image's aspect ratio.
    """
    projection = np.array(region_3d.window_matrix, dtype=np.float64)
    region_aspect = region_width / max(region_height, 1)
    image_aspect = width / max(height, 1)
    projection[0, :] *= region_aspect / image_aspect
    view_inverse = _inverse(region_3d.view_matrix, "3D view")
    return View(view_inverse, _inverse(projection, "3D view projection"), "3D view")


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


def choose_view(context, mode, width, height, allow_viewport):
    """The View setting's view ('AUTO', 'CAMERA' or 'VIEWPORT') for a width x height image."""
    region_3d, region = _viewport(context) if allow_viewport else (None, None)
    if mode == "VIEWPORT" and region_3d is None:
        raise ViewError("No 3D Viewport to render from: open one, or set View to Active Camera")
    use_viewport = region_3d is not None and (
        mode == "VIEWPORT" or (mode == "AUTO" and region_3d.view_perspective != "CAMERA"))
    if use_viewport:
        return viewport_view(region_3d, region.width, region.height, width, height)
    return camera_view(context.scene, context.evaluated_depsgraph_get(), width, height)


def centred_region(width, height, size):
    """(x0, y0, x1, y1), x1/y1 exclusive: the centred size x size square, None for size 0."""
    if size <= 0 or (size >= width and size >= height):
        return None
    w, h = min(size, width), min(size, height)
    x0, y0 = (width - w) // 2, (height - h) // 2
    return (x0, y0, x0 + w, y0 + h)


def light_position(lights, view):
    """The first scene light, else a headlight at the eye (so every preview is lit)."""
    if len(lights):
        return np.asarray(lights[0], np.float64)
    return view.eye
