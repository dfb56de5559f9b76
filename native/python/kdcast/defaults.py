"""kdcast.DEFAULTS: every setting's default and the values it accepts, in one place.

``DEFAULTS[name]`` is a :class:`Setting` for each keyword argument of :class:`kdcast.KdTree`, the
queries (``intersect``, ``occluded``, :func:`kdcast.collide`), :func:`kdcast.render` and the
presets (``resolution_scale``). The defaults and bounds of the native arguments are read from the
native module itself (``SweepConfig``, ``RenderSettings`` and the limits the core and the bindings
check), so these are the numbers the build and the renderer use and refuse, not a copy of them.
The presets and the Blender add-on's settings are built from this table.

Bounds are inclusive. Floating-point settings are float32 in the core and in Blender, so "greater
than 0" reads as ``minimum=1e-45``, the smallest positive float32; ``maximum=math.inf`` means no
upper bound.

Automatic values
----------------
Two settings have an automatic value, spelled ``None`` in Python:

* ``threads=None``: all cores, ``kdcast.hardware_threads()`` of them. A count is 1 or more.
* ``max_depth=None``: ``round(8 + 1.3 log2 N)`` for N triangles, ``KdTree.default_max_depth(N)``.
  A number is the depth itself: 0 makes the root a leaf (the linear list).

Layers without a ``None`` say it their own way, and each translates it in one place: the add-on's
Threads and Max Depth settings have a mode (Automatic / Fixed) beside the number, the headless
scripts leave ``--threads`` out, and the C++ core stores ``threads = 0`` and ``max_depth = -1``,
which the bindings write for ``None``.
"""
import operator
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ._kdcast import _settings


@dataclass(frozen=True)
class Setting:
    """A setting's default and the values kdcast accepts for it."""
    name: str
    default: object         # None: automatic (see ``automatic``) or a required argument
    doc: str                # what it does, for people
    minimum: object = None  # smallest accepted number, included (None for flags and choices)
    maximum: object = None  # largest accepted number, included
    choices: tuple = ()     # the accepted names of a choice
    automatic: str = ""     # what None means, for the settings that take None

    def accepts(self, value):
        """True when kdcast takes ``value`` for this setting (and False where it raises)."""
        if value is None:
            return bool(self.automatic)
        if self.choices:
            return isinstance(value, str) and value in self.choices
        if isinstance(value, bool) or self.minimum is None:
            return isinstance(value, bool) and self.minimum is None
        if isinstance(self.minimum, int):
            try:
                value = operator.index(value)
            except TypeError:
                return False
            return self.minimum <= value <= self.maximum
        if not isinstance(value, (int, float, np.floating, np.integer)):
            return False
        # The core compares float32 values: NaN fails both comparisons.
        with np.errstate(over="ignore"):
            value = np.float32(value)
        return bool(np.float32(self.minimum) <= value <= np.float32(self.maximum))


_DOCS = {
    "traversal_cost": "K_T, the SAH cost of stepping through one node: higher makes splits look "
                      "dearer, so trees are shallower",
    "intersection_cost": "K_I, the SAH cost of one ray-triangle test: higher makes leaves look "
                         "dearer, so trees are deeper",
    "empty_bonus": "lambda, the SAH cost factor of a split that cuts off empty space (below 1 "
                   "rewards it; 1 turns the bonus off)",
    "max_depth": "deepest tree level",
    "clip": "perfect splits: clip each triangle to the node's box before splitting (off: plain "
            "triangle bounds, a faster build of a slower tree)",
    "leaf_size": "nodes with at most this many triangles become leaves without a sweep; 0 lets the "
                 "SAH decide every leaf",
    "max_duplication": "bound on reference growth: at most this many references per triangle "
                       "(inf: no bound)",
    "algorithm": "'nlog2n' sorts every node's events, 'nlogn' sorts once at the root; the same tree",
    "threads": "worker threads of the build, the queries, the render and collide",
    "intersector": "the ray-triangle test: 'watertight' (float32, no leaks through shared edges), "
                   "'fast' (Moller-Trumbore, may leak) or 'float64' (watertight in double)",
    "shading": "kdcast.render's lighting: 'simple' ((0.5 + |N.L|) Kd) or 'brdf' (Blinn-Phong "
               "microfacet with Schlick Fresnel), or 'cost': each pixel coloured by the work its "
               "ray did in the accelerator",
    "cost": "what shading='cost' shows per pixel: 'nodes' (interior nodes visited), 'leaves', "
            "'tests' (ray-triangle tests) or 'sah' (K_T * nodes + K_I * tests, the builder's cost)",
    "shadows": "kdcast.render traces a shadow ray toward the light",
    "smooth_normals": "kdcast.render interpolates the scene's vertex normals",
    "shadow_offset": "where shadow rays start: 'scaled' (off the surface by the hit's magnitude, "
                     "then 1e-3 along L) or 'fixed' (the course's hit point + 1e-3 along L)",
    "width": "image width in pixels (a required argument of kdcast.render)",
    "height": "image height in pixels (a required argument of kdcast.render)",
    "resolution_scale": "a preset renders at this fraction of the width and height, then "
                        "kdcast.upscale()s to the full size",
}

_AUTOMATIC = {
    "threads": "all cores (kdcast.hardware_threads())",
    "max_depth": "round(8 + 1.3 log2 N) for N triangles (KdTree.default_max_depth(N))",
}

# The smallest positive float32, written as the native minimums are (their shortest decimal).
_SMALLEST_POSITIVE_FLOAT32 = 1e-45


def _table():
    native = dict(_settings())
    # The presets' own setting: checked by kdcast.scaled_size, in (0, 1].
    native["resolution_scale"] = dict(default=1.0, minimum=_SMALLEST_POSITIVE_FLOAT32, maximum=1.0)
    return {name: Setting(name=name, doc=_DOCS[name], automatic=_AUTOMATIC.get(name, ""),
                          default=entry["default"], minimum=entry.get("minimum"),
                          maximum=entry.get("maximum"), choices=tuple(entry.get("choices", ())))
            for name, entry in native.items()}


DEFAULTS = MappingProxyType(_table())
