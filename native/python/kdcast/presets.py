"""Draft / Balanced / Exact: points on the measured speed-versus-accuracy trade.

Each preset is chosen from the Pareto front that ``bench/bench_tradeoff.py`` measures (docs/tradeoff.md,
"The presets measured", has the numbers). A preset has four parts:

* ``build``: keyword arguments of :class:`kdcast.KdTree`;
* ``query``: keyword arguments of ``KdTree.intersect`` / ``occluded``;
* ``render``: keyword arguments of :func:`kdcast.render`;
* ``resolution_scale``: render at this fraction of the width and height, then :func:`upscale`.

Use ``kdcast.preset("draft")`` for a fresh copy to change freely. A preset starts from
``kdcast.DEFAULTS`` and names only what it changes.
"""
import copy

import numpy as np

from .defaults import DEFAULTS

PRESET_NAMES = ("draft", "balanced", "exact")
# The KdTree arguments a preset sets (the rest keep their defaults).
BUILD_SETTINGS = ("traversal_cost", "intersection_cost", "empty_bonus", "max_depth", "clip", "leaf_size")


def _preset(build=None, intersector=DEFAULTS["intersector"].default,
            resolution_scale=DEFAULTS["resolution_scale"].default,
            shadow_offset=DEFAULTS["shadow_offset"].default):
    defaults = {name: DEFAULTS[name].default for name in BUILD_SETTINGS}
    return {"build": {**defaults, **(build or {})}, "query": dict(intersector=intersector),
            "render": dict(intersector=intersector, shadow_offset=shadow_offset),
            "resolution_scale": resolution_scale}


PRESETS = {
    # The fastest point of the measured front for "build, then a frame" (docs/tradeoff.md, "Why
    # these points"): plain triangle bounds (no clipping) and K_T = 40, which makes splits look dearer,
    # build a tree of about a third of the nodes faster, and trace it almost as fast; half the
    # width and height cast a quarter of the rays. The watertight test stays: since primary rays
    # travel in sixteen-ray packets it is faster than the single-ray Möller–Trumbore test ("fast"),
    # which can also leak through an edge a ray hits exactly.
    "draft": _preset(dict(traversal_cost=40.0, clip=False), intersector="watertight", resolution_scale=0.5),
    # The defaults: Wald & Havran's constants, perfect splits, the watertight float32 test.
    "balanced": _preset(),
    # The watertight test in double on double rays: the same hit and triangle as the float64
    # reference on every ray tested, at full resolution.
    "exact": _preset(intersector="float64"),
}


def preset(name):
    """A copy of ``PRESETS[name]`` (case-insensitive): ``{"build", "query", "render", "resolution_scale"}``."""
    key = str(name).lower()
    if key not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESET_NAMES)}")
    return copy.deepcopy(PRESETS[key])


def scaled_size(width, height, resolution_scale):
    """The (width, height) a frame is rendered at before :func:`upscale`: at least one pixel."""
    if not DEFAULTS["resolution_scale"].accepts(resolution_scale):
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
