"""The Cost View panel's colour legend: the colour map as a row of icons (bpy.utils.previews),
the legend's numbers beside them come from the last cost render (cost_view.summary)."""

import bpy
import bpy.utils.previews

from . import cost_view, native

SEGMENTS = 8   # icons in the legend's row
ICON_SIZE = 32

_previews = None
_icons = ()


def icon_ids():
    """The legend's icon ids, left (the range's low end) to right; made on first use, () where
    Blender cannot make previews (no window) or kdcast does not load."""
    global _previews, _icons
    if _icons:
        return _icons
    kdcast = native.load()
    if kdcast is None or bpy.app.background:
        return ()
    _previews = bpy.utils.previews.new()
    icons = []
    for k, rgba in enumerate(cost_view.legend_segments(kdcast.cost_colour_map(), SEGMENTS, ICON_SIZE)):
        preview = _previews.new("kdcast_cost_legend_{}".format(k))
        pixels = rgba[::-1].ravel()  # previews store rows from the bottom
        preview.icon_size = preview.image_size = (ICON_SIZE, ICON_SIZE)
        preview.icon_pixels_float = pixels
        preview.image_pixels_float = pixels
        icons.append(preview.icon_id)
    _icons = tuple(icons)
    return _icons


def register():
    pass


def unregister():
    global _previews, _icons
    if _previews is not None:
        bpy.utils.previews.remove(_previews)
    _previews, _icons = None, ()
