"""The Scene settings offer exactly what kdcast accepts (kdcast.DEFAULTS), and Threads and Max
Depth spell kdcast's automatic value (None) as the AUTO mode beside their number."""

import bpy
import numpy as np
import pytest

import scenes

# Add-on property -> kdcast.DEFAULTS entry whose range it offers.
RANGES = {"traversal_cost": "traversal_cost", "intersection_cost": "intersection_cost",
          "empty_bonus": "empty_bonus", "max_depth": "max_depth", "leaf_size": "leaf_size",
          "threads": "threads", "resolution_x": "width", "resolution_y": "height",
          "resolution_scale": "resolution_scale"}


def rna(name):
    return bpy.types.Scene.bl_rna.properties["kdcast"].fixed_type.properties[name]


def shown_minimum(p, setting):
    """kdcast's minimum, or for a float field the smallest value its decimals can show (kdcast's
    "greater than 0", 1e-45, would read 0.000)."""
    if p.type == "FLOAT":
        return max(setting.minimum, 10.0 ** -p.precision)
    return setting.minimum


@pytest.mark.parametrize("prop", sorted(RANGES))
def test_each_range_is_the_one_kdcast_accepts(kdcast, prop):
    setting = kdcast.DEFAULTS[RANGES[prop]]
    p = rna(prop)
    assert np.float32(p.hard_min) == np.float32(shown_minimum(p, setting)), prop
    assert setting.accepts(p.hard_min) and setting.accepts(p.hard_max), prop
    if p.type == "FLOAT":  # the smallest value reads as what it is, never 0.000
        assert float("{:.{}f}".format(p.hard_min, p.precision)) > 0, prop
    assert np.float32(p.hard_max) == np.float32(setting.maximum), prop
    if setting.default is not None:
        assert p.default == pytest.approx(setting.default)


@pytest.mark.parametrize("prop", ["traversal_cost", "intersection_cost", "empty_bonus", "leaf_size"])
def test_the_bounds_build_and_past_them_blender_stops(addon, kdcast, prop):
    scenes.cube()
    settings = bpy.context.scene.kdcast
    setting = kdcast.DEFAULTS[prop]
    for bound in (setting.minimum, min(setting.maximum, 1e6 if prop != "leaf_size" else 64)):
        setattr(settings, prop, bound)
        assert bpy.ops.kdcast.build_tree() == {"FINISHED"}, (prop, bound)
    setattr(settings, prop, type(setting.minimum)(-1))  # Blender clamps to the range
    assert np.float32(getattr(settings, prop)) == np.float32(shown_minimum(rna(prop), setting))


def test_the_old_zero_costs_cannot_be_set(addon):
    settings = bpy.context.scene.kdcast
    settings.traversal_cost = settings.intersection_cost = 0.0
    assert settings.traversal_cost > 0 and settings.intersection_cost > 0


def test_enum_items_are_kdcasts_choices(kdcast):
    for prop in ("intersector", "shadow_offset"):
        items = [item.identifier for item in rna(prop).enum_items]
        assert items == [name.upper() for name in kdcast.DEFAULTS[prop].choices]
        assert rna(prop).default == kdcast.DEFAULTS[prop].default.upper()


def test_automatic_by_default(addon):
    settings = bpy.context.scene.kdcast
    assert settings.threads_mode == "AUTO" and settings.max_depth_mode == "AUTO"
    arguments = addon.build_params.kdtree_arguments(settings)
    assert arguments["threads"] is None and arguments["max_depth"] is None


def test_a_number_set_is_a_fixed_number(addon, kdcast):
    scenes.cube()
    settings = bpy.context.scene.kdcast
    settings.max_depth = 0  # a depth, not "automatic": the root is a leaf
    settings.threads = 1
    assert settings.max_depth_mode == "FIXED" and settings.threads_mode == "FIXED"
    assert settings.preset == "CUSTOM"
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    state = addon.session.state()
    assert state.stats["nodes"] == 1 and state.threads == 1
    settings.max_depth_mode = settings.threads_mode = "AUTO"
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    state = addon.session.state()
    assert state.stats["nodes"] > 1 and state.threads is None
    assert addon.report.build_report(bpy.context)["threads"] == kdcast.hardware_threads()


def test_a_preset_makes_the_depth_automatic_again(addon):
    settings = bpy.context.scene.kdcast
    settings.max_depth = 5
    settings.preset = "BALANCED"
    assert settings.max_depth_mode == "AUTO" and settings.max_depth == 5
    assert addon.build_params.kdtree_arguments(settings)["max_depth"] is None


def test_no_setting_is_animatable():
    """Nobody keyframes a kd-tree setting: no animation dot beside any of them in the panel."""
    group = bpy.types.Scene.bl_rna.properties["kdcast"].fixed_type
    animatable = [p.identifier for p in group.properties
                  if p.identifier not in {"rna_type", "name"} and p.is_animatable]
    assert not animatable


def test_tooltips_of_native_settings_are_kdcasts_docs(kdcast):
    for prop, name in RANGES.items():
        doc = kdcast.DEFAULTS[name].doc
        assert rna(prop).description.lower().startswith(doc.lower()), prop


def test_panel_draws_the_modes(addon):
    from test_ui import draw_all
    props = {entry["name"] for entry in draw_all(addon) if entry["kind"] == "prop"}
    assert {"threads_mode", "threads", "max_depth_mode", "max_depth"} <= props
