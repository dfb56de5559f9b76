"""The preview's image datablock "kdcast Preview": written with foreach_set, shown in Image Editors.

The image holds 8 bits per channel in the sRGB colour space: the renderer's values clamped to
[0, 1] and rounded to the nearest of 256 levels, as the course framework put them on screen and
as kdcast_run.py writes preview.png. Blender shows such an image as it is stored, so the 0.25
background is grey 64 in the Image Editor. (A float image is scene-linear to Blender whatever its
colour-space setting: 3.4 shows its 0.25 through the sRGB curve, as grey 137.)
"""

import bpy
import numpy as np

from .owned import OWNED_KEY

PREVIEW_IMAGE_NAME = "kdcast Preview"
COLOUR_SPACE = "sRGB"
LEVELS = 255


def displayed_values(rgb):
    """What the image stores for float values: clamped to [0, 1], rounded to k / 255."""
    rgb = np.nan_to_num(np.asarray(rgb, np.float32), nan=0.0, posinf=1.0, neginf=0.0)
    return np.rint(np.clip(rgb, 0.0, 1.0) * LEVELS) / LEVELS


def _preview_image(width, height):
    image = bpy.data.images.get(PREVIEW_IMAGE_NAME)
    if image is not None and image.is_float:
        # A float image with our name (from an older kdcast) would show washed out: replace it.
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(PREVIEW_IMAGE_NAME, width, height, alpha=True,
                                    float_buffer=False)
        image[OWNED_KEY] = True
    elif image.source == "GENERATED":
        if (image.generated_width, image.generated_height) != (width, height):
            image.generated_width, image.generated_height = width, height
    elif tuple(image.size) != (width, height):
        image.scale(width, height)
    if image.colorspace_settings.name != COLOUR_SPACE:
        image.colorspace_settings.name = COLOUR_SPACE
    return image


def write_preview(rgb):
    """Store a (height, width, 3) float image (row 0 at the bottom) in "kdcast Preview"."""
    rgb = displayed_values(rgb)
    height, width = rgb.shape[:2]
    image = _preview_image(width, height)
    rgba = np.ones((height, width, 4), np.float32)
    rgba[..., :3] = rgb
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image


def read_pixels(image):
    """(height, width, 4) float32 copy of an image's pixels."""
    width, height = image.size
    pixels = np.empty(width * height * image.channels, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(height, width, image.channels)


def show_in_image_editors(window_manager, image):
    """Show ``image`` in the open Image Editors (pinned editors keep their image); count them.
    An editor that cannot show all of it at its zoom zooms out until it can (View All)."""
    shown = 0
    for window in window_manager.windows:
        screen = window.screen
        if screen is None:
            continue
        for area in screen.areas:
            if area.type != "IMAGE_EDITOR":
                continue
            space = area.spaces.active
            if getattr(space, "use_image_pin", False) and space.image is not image:
                continue
            space.image = image
            _fit(window, area, image)
            area.tag_redraw()
            shown += 1
    return shown


# {Image Editor area (as_pointer): (image name, size)} each editor was last fitted to.
_fitted = {}


def _fit(window, area, image):
    """View All in ``area`` when it shows ``image`` for the first time or at a new size: 1:1
    where the image fits, else the largest power-of-two zoom that shows all of it. (The
    editor's own zoom reading lags until it redraws, so the size decides, not the zoom.)
    A re-render at the same size keeps the zoom and pan the user chose."""
    region = next((r for r in area.regions if r.type == "WINDOW"), None)
    if region is None or not hasattr(bpy.context, "temp_override"):  # temp_override: 3.2+
        return
    shown = (image.name, tuple(image.size))
    if _fitted.get(area.as_pointer()) == shown:
        return
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.image.view_all(fit_view=False)
    _fitted[area.as_pointer()] = shown
