"""build_params: the add-on's settings as kdcast arguments, kdcast.DEFAULTS as property ranges."""

from types import SimpleNamespace

import numpy as np
import pytest

from kdcast_addon import build_params
from kdcast_addon.build_params import AUTO, FIXED


def settings(**changes):
    """Stands in for scene.kdcast with the add-on's defaults."""
    values = dict(traversal_cost=15.0, intersection_cost=20.0, empty_bonus=0.8, max_depth_mode=AUTO,
                  max_depth=64, clip=True, leaf_size=0, threads_mode=AUTO, threads=2,
                  intersector="WATERTIGHT", shadow_offset="SCALED", resolution_scale=1.0)
    values.update(changes)
    return SimpleNamespace(**values)


def test_automatic_modes_pass_none():
    args = build_params.kdtree_arguments(settings(max_depth=7, threads=3))
    assert args["max_depth"] is None and args["threads"] is None


def test_fixed_modes_pass_the_numbers():
    args = build_params.kdtree_arguments(settings(max_depth_mode=FIXED, max_depth=0,
                                                  threads_mode=FIXED, threads=3))
    assert args["max_depth"] == 0 and args["threads"] == 3  # 0 is a depth, not "automatic"


def test_the_arguments_build_the_same_tree_as_kdcast_defaults(kdcast):
    rng = np.random.default_rng(0)
    vertices = rng.uniform(-1, 1, (300, 3)).astype(np.float32)
    triangles = rng.integers(0, 300, (100, 3)).astype(np.int32)
    mine = kdcast.KdTree(vertices, triangles, **build_params.kdtree_arguments(settings()))
    assert mine.stats["nodes"] == kdcast.KdTree(vertices, triangles).stats["nodes"]
    assert mine.stats["sah_cost"] == kdcast.KdTree(vertices, triangles).stats["sah_cost"]


def test_tree_key_leaves_out_only_the_threads():
    key = build_params.tree_key(settings(threads_mode=FIXED))
    args = build_params.kdtree_arguments(settings(threads_mode=FIXED))
    assert "threads" not in key and key == {k: v for k, v in args.items() if k != "threads"}
    assert key == build_params.tree_key(settings(threads=9))


@pytest.mark.parametrize("count", [None, 1, 7])
def test_set_threads_round_trips(count):
    s = settings()
    build_params.set_threads(s, count)
    assert build_params.threads(s) == count


def test_thread_total(kdcast):
    assert build_params.thread_total(kdcast, None) == kdcast.hardware_threads()
    assert build_params.thread_total(kdcast, 3) == 3


@pytest.mark.parametrize("name", ["draft", "balanced", "exact"])
def test_preset_settings_give_the_presets_arguments(kdcast, name):
    values = build_params.preset_settings(kdcast, name)
    s = settings(**{"max_depth_mode": FIXED, "max_depth": 5, **values})  # a preset's mode wins
    preset = kdcast.preset(name)
    assert build_params.tree_key(s) == preset["build"]
    assert s.intersector.lower() == preset["render"]["intersector"]
    assert s.shadow_offset.lower() == preset["render"]["shadow_offset"]
    assert s.resolution_scale == preset["resolution_scale"]
    assert set(values) <= set(build_params.PRESET_SETTINGS)


def test_a_preset_with_a_fixed_depth_sets_the_mode_and_the_number(kdcast, monkeypatch):
    fixed = kdcast.preset("balanced")
    fixed["build"]["max_depth"] = 12
    monkeypatch.setattr(kdcast, "preset", lambda name: fixed)
    values = build_params.preset_settings(kdcast, "balanced")
    assert values["max_depth_mode"] == FIXED and values["max_depth"] == 12


@pytest.mark.parametrize("name", ["traversal_cost", "intersection_cost", "empty_bonus", "leaf_size",
                                  "max_depth", "threads", "width", "height", "resolution_scale"])
def test_property_ranges_are_kdcasts(kdcast, name):
    options = build_params.number_options(kdcast, name, default=1)
    setting = kdcast.DEFAULTS[name]
    assert (options["min"], options["max"]) == (setting.minimum, setting.maximum)
    assert options["default"] == (setting.default if setting.default is not None else 1)
    assert setting.accepts(options["default"])


def test_without_the_native_module_only_the_given_default_is_known():
    assert build_params.number_options(None, "threads") == {}
    assert build_params.number_options(None, "width", default=640) == {"default": 640}
    assert build_params.fixed_start(None, "threads") is None


def test_fixed_modes_start_at_every_core_and_the_deepest_level(kdcast):
    assert build_params.fixed_start(kdcast, "threads") == kdcast.hardware_threads()
    assert build_params.fixed_start(kdcast, "max_depth") == kdcast.DEFAULTS["max_depth"].maximum


@pytest.mark.parametrize("name", ["intersector", "shadow_offset"])
def test_choice_items_are_kdcasts_names(kdcast, name):
    texts = {choice: (choice.title(), "about " + choice) for choice in kdcast.DEFAULTS[name].choices}
    items = build_params.choice_items(kdcast, name, texts)
    assert [item[0].lower() for item in items] == list(kdcast.DEFAULTS[name].choices)
    assert build_params.choice_items(None, name, texts) == items


@pytest.mark.parametrize("name", ["traversal_cost", "intersection_cost", "empty_bonus",
                                  "resolution_scale"])
def test_a_shown_float_range_starts_at_a_value_the_panel_can_show(kdcast, name):
    """kdcast's "greater than 0" (1e-45) would read 0.000 in a field of three decimals: the
    minimum becomes the field's smallest visible step, still inside kdcast's range."""
    options = build_params.number_options(kdcast, name, precision=3)
    setting = kdcast.DEFAULTS[name]
    assert options["min"] == max(setting.minimum, 1e-3) and options["precision"] == 3
    assert setting.accepts(options["min"]) and setting.accepts(options["max"])
    assert "{:.3f}".format(options["min"]) != "0.000"


def test_tooltips_are_kdcasts_docs_sentence_cased(kdcast):
    text = build_params.description_of(kdcast, "leaf_size")
    assert text[0].isupper() and text[1:] == kdcast.DEFAULTS["leaf_size"].doc[1:]
    assert build_params.description_of(None, "leaf_size") == ""
