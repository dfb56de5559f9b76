"""Draft / Balanced / Exact: points on the measured speed-versus-accuracy trade.

Each preset is chosen from the Pareto front that ``bench/bench_tradeoff.py`` measures (the README's
"Speed versus accuracy" section has the numbers). A preset has four parts:

* ``build``: keyword arguments of :class:`kdcast.KdTree`;
* ``query``: keyword arguments of ``KdTree.intersect`` / ``occluded``;
* ``render``: keyword arguments of :func:`kdcast.render`;
* ``resolution_scale``: render at this fraction of the width and height, then :func:`upscale`.

Use ``kdcast.preset("draft")`` for a fresh copy to change freely.
"""
import copy

import numpy as np

PRESET_NAMES = ("draft", "balanced", "exact")

PRESETS = {
    # Fastest point of the front: plain triangle bounds (no clipping) build several times faster,
    # small nodes stop splitting, Möller–Trumbore skips the watertight test's exact-zero redo,
    # and a half-resolution frame casts a quarter of the rays.
    "draft": {
        "build": dict(traversal_cost=15.0, intersection_cost=20.0, empty_bonus=0.8, max_depth=None,
                      clip=False, leaf_size=2),
        "query": dict(intersector="fast"),
        "render": dict(intersector="fast", shadow_offset="scaled"),
        "resolution_scale": 0.5,
    },
    # Today's defaults: Wald & Havran's constants, perfect splits, the watertight float32 test.
    "balanced": {
        "build": dict(traversal_cost=15.0, intersection_cost=20.0, empty_bonus=0.8, max_depth=None,
                      clip=True, leaf_size=0),
        "query": dict(intersector="watertight"),
        "render": dict(intersector="watertight", shadow_offset="scaled"),
        "resolution_scale": 1.0,
    },
    # The watertight test in double on double rays: the same hit and triangle as the float64
    # reference on every ray tested, at full resolution.
    "exact": {
        "build": dict(traversal_cost=15.0, intersection_cost=20.0, empty_bonus=0.8, max_depth=None,
                      clip=True, leaf_size=0),
        "query": dict(intersector="float64"),
        "render": dict(intersector="float64", shadow_offset="scaled"),
        "resolution_scale": 1.0,
    },
}


def preset(name):
    """A copy of ``PRESETS[name]`` (case-insensitive): ``{"build", "query", "render", "resolution_scale"}``."""
    key = str(name).lower()
    if key not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESET_NAMES)}")
    return copy.deepcopy(PRESETS[key])


def scaled_size(width, height, resolution_scale):
    """The (width, height) a frame is rendered at before :func:`upscale`: at least one pixel."""
    if not (0.0 < resolution_scale <= 1.0):
        raise ValueError(f"resolution_scale must be in (0, 1], got {resolution_scale}")
    return max(1, int(round(width * resolution_scale))), max(1, int(round(height * resolution_scale)))


def upscale(image, width, height):
    """Nearest-neighbour resize of an (h, w, C) image to (height, width, C): each output pixel
    takes the rendered pixel whose footprint holds its centre."""
    image = np.asarray(image)
    h, w = image.shape[:2]
    if (h, w) == (height, width):
        return image
    rows = np.minimum(((np.arange(height) + 0.5) * h / height).astype(np.intp), h - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * w / width).astype(np.intp), w - 1)
    return image[rows[:, None], cols[None, :]]
