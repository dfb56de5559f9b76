"""kdcast: an SAH kd-tree (Wald & Havran 2006 sweep build) for ray casting triangle scenes.

The heavy lifting is in the native module ``kdcast._kdcast``; this package re-exports it and adds
the small pieces that read better in Python: every setting's default and range (``DEFAULTS``) and
the Draft / Balanced / Exact presets.
"""
from ._kdcast import *  # noqa: F401,F403  (KdTree, BruteForce, Hits, sweep_trace, ...)
from ._kdcast import _sweep_step_locations
from .defaults import DEFAULTS, Setting  # noqa: F401
from .presets import PRESET_NAMES, PRESETS, preset, scaled_size, upscale  # noqa: F401

# The project's one version: pyproject.toml reads it from here, and tests/addon checks that the
# add-on's bl_info and blender_manifest.toml (literals Blender reads without running Python) agree.
__version__ = "0.1.0"

SWEEP_STEPS = tuple(_sweep_step_locations())  # in the paper's order, as sweep_builder.cpp lists them


def sweep_steps():
    """Where each step of the sweep builder lives in the source.

    Returns ``{step: (file, first_line, last_line)}`` with ``file`` relative to the repository root.
    The line numbers are recorded by markers in the C++ source when the module is compiled.
    """
    return dict(_sweep_step_locations())
