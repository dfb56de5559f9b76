"""The Preset setting: Draft / Balanced / Exact write kdcast.PRESETS into the build and preview
settings, editing one of those by hand makes it Custom, and the preview and build use them."""

import bpy
import numpy as np
import pytest

import scenes
from test_preview import HEIGHT, WIDTH, camera_matrices, displayed, preview_pixels
from test_ui import draw_all


def current(settings, expected):
    """The settings a preset writes, as they are now."""
    return {name: getattr(settings, name) for name in expected}


def preset_values(addon, kdcast, name):
    return addon.build_params.preset_settings(kdcast, name)


def approx(values):
    return {k: pytest.approx(v) if isinstance(v, float) else v for k, v in values.items()}


def test_defaults_are_the_balanced_preset(addon, kdcast):
    settings = bpy.context.scene.kdcast
    assert settings.preset == "BALANCED"
    expected = preset_values(addon, kdcast, "balanced")
    assert set(addon.build_params.PRESET_SETTINGS) - set(expected) <= {"max_depth"}  # automatic
    assert current(settings, expected) == approx(expected)


@pytest.mark.parametrize("name", ["DRAFT", "EXACT", "BALANCED"])
def test_choosing_a_preset_writes_its_settings(addon, kdcast, name):
    settings = bpy.context.scene.kdcast
    settings.preset = "DRAFT" if name != "DRAFT" else "EXACT"
    settings.preset = name
    assert settings.preset == name
    expected = preset_values(addon, kdcast, name.lower())
    assert current(settings, expected) == approx(expected)
    build = addon.build_params.kdtree_arguments(settings)
    for key, value in kdcast.PRESETS[name.lower()]["build"].items():
        assert build[key] == (pytest.approx(value) if isinstance(value, float) else value), key


@pytest.mark.parametrize("setting, value", [("traversal_cost", 33.0), ("leaf_size", 3), ("clip", False),
                                            ("intersector", "FAST"), ("shadow_offset", "FIXED"),
                                            ("resolution_scale", 0.25)])
def test_editing_a_setting_by_hand_makes_it_custom(addon, kdcast, setting, value):
    settings = bpy.context.scene.kdcast
    settings.preset = "EXACT"
    setattr(settings, setting, value)
    assert settings.preset == "CUSTOM"
    assert getattr(settings, setting) == (pytest.approx(value) if isinstance(value, float) else value)
    settings.preset = "EXACT"  # and back: the preset's values again
    expected = preset_values(addon, kdcast, "exact")
    assert current(settings, expected) == approx(expected)


def test_settings_outside_the_presets_keep_the_preset(addon):
    settings = bpy.context.scene.kdcast
    settings.preset = "DRAFT"
    settings.shading, settings.resolution_x, settings.threads = "BRDF", 123, 1
    assert settings.preset == "DRAFT"


def test_draft_build_uses_the_draft_tree(addon, kdcast):
    scenes.the_scene()
    bpy.context.scene.kdcast.preset = "DRAFT"
    assert bpy.ops.kdcast.build_tree() == {"FINISHED"}
    state = addon.session.state()
    direct = kdcast.KdTree(state.arrays.vertices, state.arrays.triangles, **kdcast.preset("draft")["build"])
    for key in ("nodes", "leaves", "references"):
        assert state.stats[key] == direct.stats[key], key


def direct_render(addon, kdcast, objects, width, height, **kwargs):
    arrays = addon.session.state().arrays
    scene = kdcast.Scene(arrays.vertices, arrays.triangles, triangle_object=arrays.triangle_material,
                         object_diffuse=arrays.material_diffuse, object_specular=arrays.material_specular,
                         object_roughness=arrays.material_roughness)
    tree = addon.session.state().tree
    view_inverse, projection_inverse = camera_matrices(objects["camera"], width, height)
    image, _ = kdcast.render(scene, tree, view_inverse, projection_inverse, width, height,
                             np.array(objects["light"].location), **kwargs)
    return image


def test_draft_preview_is_half_resolution_upscaled(addon, kdcast):
    objects = scenes.the_scene()
    settings = bpy.context.scene.kdcast
    settings.resolution_x, settings.resolution_y = WIDTH, HEIGHT
    settings.shading, settings.tone = "SHADOWS", "CLIP"  # the renderer's values as they are
    settings.preset = "DRAFT"
    draft = kdcast.preset("draft")
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    w, h = kdcast.scaled_size(WIDTH, HEIGHT, draft["resolution_scale"])
    assert (w, h) == (WIDTH // 2, HEIGHT // 2)
    expected = kdcast.upscale(direct_render(addon, kdcast, objects, w, h, shading="simple", shadows=True,
                                            **draft["render"]), WIDTH, HEIGHT)
    np.testing.assert_allclose(preview_pixels()[..., :3], displayed(expected), rtol=0, atol=1e-6)
    assert addon.session.state().pixels == w * h  # the rays cast, before upscaling


def test_intersector_and_shadow_offset_reach_the_renderer(addon, kdcast):
    objects = scenes.the_scene()
    settings = bpy.context.scene.kdcast
    settings.resolution_x, settings.resolution_y = WIDTH, HEIGHT
    settings.shading, settings.tone = "SHADOWS", "CLIP"  # the renderer's values as they are
    settings.intersector, settings.shadow_offset = "FLOAT64", "FIXED"
    assert settings.preset == "CUSTOM"
    assert bpy.ops.kdcast.render_preview() == {"FINISHED"}
    expected = direct_render(addon, kdcast, objects, WIDTH, HEIGHT, shading="simple", shadows=True,
                             intersector="float64", shadow_offset="fixed")
    np.testing.assert_allclose(preview_pixels()[..., :3], displayed(expected), rtol=0, atol=1e-6)


def test_panel_shows_the_preset_and_its_settings(addon):
    props = {entry["name"] for entry in draw_all(addon) if entry["kind"] == "prop"}
    assert {"preset", "leaf_size", "resolution_scale", "intersector", "shadow_offset"} <= props
