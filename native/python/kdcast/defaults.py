"""kdcast.DEFAULTS: every setting's default and the values it accepts, in one place.

``DEFAULTS[name]`` is a :class:`Setting` for each keyword argument of :class:`kdcast.KdTree`, the
queries (``intersect``, ``occluded``, :func:`kdcast.collide`), :func:`kdcast.render` and the
presets (``resolution_scale``). :class:`kdcast.InstanceTree` builds its top level with the same
``traversal_cost``, ``intersection_cost``, ``empty_bonus``, ``max_depth`` and ``threads`` (the
same defaults and bounds: both read ``SweepConfig``); its queries take ``threads``. The defaults and bounds of the native arguments are read from the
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
* ``max_depth=None``: ``round(8 + 1.3 log2 N)`` for N triangles, ``KdTree.default_max_depth(N)``
  (for an InstanceTree's top level, N instances). A number is the depth itself: 0 makes the root a
  leaf (the linear list).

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


# What each setting does for the person choosing it, and when to change it: the add-on's tooltips
# are these texts (sentence-cased), so they name no paper, formula or symbol.
_DOCS = {
    "traversal_cost": "how dear the build counts stepping through one tree node: raise it for a "
                      "smaller, shallower tree that builds faster; lower it for a deeper one",
    "intersection_cost": "how dear the build counts testing one triangle: raise it for a deeper "
                         "tree with smaller leaves (faster rays, slower build, more memory)",
    "empty_bonus": "how much the build favours cutting off empty space (1: no preference; lower "
                   "wraps objects tighter, which speeds up rays that miss)",
    "max_depth": "deepest level the tree may reach; 0 makes one leaf of every triangle (no tree)",
    "clip": "perfect splits: fit each triangle to the node it is split in, for a faster tree; "
            "turn off for a quicker build of a slower tree",
    "leaf_size": "nodes with at most this many triangles stop splitting; 0 lets the build decide "
                 "every leaf; raise it for a quicker build of a slower tree",
    "leaf_block": "how many triangles of a leaf the build counts as one test, since a leaf tests "
                  "several at once; 1 counts every triangle (smaller leaves, deeper trees)",
    "max_duplication": "bound on reference growth: at most this many references per triangle "
                       "(inf: no bound)",
    "algorithm": "'nlog2n' sorts every node's events, 'nlogn' sorts once at the root; the same tree",
    "threads": "worker threads for the build, the preview and the queries; fewer leave cores "
               "free for other work",
    "intersector": "the ray-triangle test: 'watertight' (no ray slips through an edge two "
                   "triangles share), 'fast' (a single-ray test that can let a ray through exactly "
                   "at a shared edge) or 'float64' (watertight in double precision: slowest, most "
                   "exact)",
    "ray_order": "the order a query traces its rays in: 'auto' (scattered rays are sorted into "
                 "bundles that travel together, which is faster), 'given' (as given) or 'sorted' "
                 "(always sorted); the hits are the same either way",
    "shading": "kdcast.render's lighting: 'simple' (diffuse, both faces lit) or 'brdf' (diffuse "
               "plus glossy highlights), or 'cost': each pixel coloured by the work its ray did "
               "in the accelerator",
    "cost": "what shading='cost' shows per pixel: 'nodes' (interior nodes visited), 'leaves', "
            "'tests' (ray-triangle tests) or 'sah' (K_T * nodes + K_I * tests, the builder's cost)",
    "shadows": "kdcast.render traces a shadow ray toward the light",
    "smooth_normals": "shade with the vertex normals blended across each triangle (smooth) "
                      "instead of each face's own normal (flat)",
    "shadow_offset": "where shadow rays start: 'scaled' (off the surface by an amount that grows "
                     "with its distance from the origin: no speckled shadows in large scenes) or "
                     "'fixed' (a small constant step toward the light)",
    "width": "image width in pixels",
    "height": "image height in pixels",
    "resolution_scale": "render at this fraction of the width and height, then enlarge to the "
                        "full size: lower is faster and blockier",
}

_AUTOMATIC = {
    "threads": "all cores (kdcast.hardware_threads())",
    "max_depth": "round(8 + 1.3 log2 N) for N triangles, or N instances for an InstanceTree "
                 "(KdTree.default_max_depth(N))",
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
